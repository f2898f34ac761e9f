"""Put this folder on PYTHONPATH on a GPU machine that uses a kernel cache filled by tools/precompile.py.

That cache holds CUBIN binaries (compiled without a GPU); Warp picks PTX instead when the driver is
at least as new as its bundled CUDA toolkit, and would then compile everything again. Setting
`warp.config.cuda_output` before Warp initialises makes it look for the CUBINs.
"""

import os

if os.environ.get("WARP_CACHE_PATH"):
    import warp

    warp.config.cuda_output = "cubin"
