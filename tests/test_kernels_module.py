"""fasttrack.kernels re-exports the public Numba kernels."""
import numba

import fasttrack.kernels as kernels


def test_every_exported_kernel_is_a_numba_dispatcher():
    for name in kernels.__all__:
        obj = getattr(kernels, name)
        assert isinstance(obj, numba.core.registry.CPUDispatcher), name
