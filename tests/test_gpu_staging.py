"""tools/gpu_site/resplit_staging.sh: the GPU machine's package staging re-split into smaller parts (a call carries
at most 64 MiB with the working tree) must come back byte for byte, with one stage.sh per part that counts them
all. On 2026-12-22 a split into more than ten parts failed (one-digit part suffixes)."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "tools", "gpu_site", "resplit_staging.sh")

# the shape of ../shared/device/prepare.sh's stage.sh (part 1 of 2): what the script rewrites per part
TEMPLATE = """#!/usr/bin/env bash
# part 1 of 2: keep it on the GPU machine; install once every part is there
set -e
S=$ROOT/devwheels; mkdir -p $S; cp .devwheels/p1/part.* $S/
have=$(ls $S/part.* | wc -l)
if [ "$have" -lt 2 ]; then echo "staged part 1 of 2 ($have present)"; exit 0; fi
cat $(ls $S/part.* | sort -t. -k2 -n) > $S/joined
echo "READY: all 2 parts installed"
"""


@pytest.mark.skipif(shutil.which("git") is None or shutil.which("split") is None, reason="needs git and split")
def test_a_resplit_into_more_than_ten_parts_stages_back_byte_for_byte(tmp_path):
    repo = tmp_path / "repo"
    (repo / ".devwheels" / "p1").mkdir(parents=True)
    (repo / ".devwheels" / "p2").mkdir()
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    payload = os.urandom(12_345)
    (repo / ".devwheels" / "p1" / "part.0").write_bytes(payload[:7000])
    (repo / ".devwheels" / "p2" / "part.1").write_bytes(payload[7000:])
    (repo / ".devwheels" / "p1" / "stage.sh").write_text(TEMPLATE)
    out = subprocess.run(["bash", SCRIPT, "1000"], cwd=repo, capture_output=True, text=True, check=True).stdout
    assert "13 parts" in out
    parts = sorted(os.listdir(repo / ".devwheels"), key=lambda d: int(d[1:]))
    assert parts == [f"p{i}" for i in range(1, 14)]
    root = tmp_path / "machine"
    env = {**os.environ, "ROOT": str(root)}
    for i in range(1, 14):  # each part's stage.sh run in turn from the repo root, as on the GPU machine
        stage = (repo / ".devwheels" / f"p{i}" / "stage.sh").read_text()
        assert f"part {i} of 13" in stage and "-lt 13" in stage and f".devwheels/p{i}/" in stage
        done = subprocess.run(["bash", f".devwheels/p{i}/stage.sh"], cwd=repo, env=env, capture_output=True,
                              text=True, check=True).stdout
        assert ("READY: all 13 parts" in done) == (i == 13)
    assert (root / "devwheels" / "joined").read_bytes() == payload
