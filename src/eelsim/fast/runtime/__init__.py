"""The compiled engine's runtime: numba's options, cache and compatibility, threads, memory.

Nothing here computes physics. :mod:`.compat` is the one module that touches numba's internals;
:mod:`.cache` holds the compile options and the source stamp of the on-disk cache; :mod:`.notice`
says when the fast path compiles; :mod:`.threads` the threading layer; :mod:`.memory` the reused
output buffers.
"""
