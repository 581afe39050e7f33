"""A cache hint for the sweep: start loading an array element that the next attempt will read.

``prefetch(array, index)`` does nothing in Python (the plain-Python reference sweep calls it as
is); in compiled code it is LLVM's ``llvm.prefetch`` on the address of element ``index`` of a
C-contiguous array in flat order. A hint cannot change a result: it is not a load, an address
outside the array is not touched, and a wrong guess costs only the memory traffic.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload


def prefetch(array: np.ndarray, index: int) -> None:
    """Hint that ``array.flat[index]`` will be read soon (no effect outside compiled code)."""


@intrinsic
def _prefetch_element(typingctx, array, index):
    signature = types.void(array, index)

    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        data = context.make_array(array_type)(context, builder, args[0]).data
        byte_pointer = ir.IntType(8).as_pointer()
        itemsize = context.get_abi_sizeof(context.get_data_type(array_type.dtype))
        index = context.cast(builder, args[1], signature.args[1], types.intp)
        offset = builder.mul(index, context.get_constant(types.intp, itemsize))
        address = builder.gep(builder.bitcast(data, byte_pointer), [offset])
        int32 = ir.IntType(32)
        function = cgutils.get_or_insert_function(
            builder.module,
            ir.FunctionType(ir.VoidType(), [byte_pointer, int32, int32, int32]),
            "llvm.prefetch.p0i8",
        )
        # Read access (0), keep in all cache levels (3), data cache (1).
        builder.call(
            function, [address, ir.Constant(int32, 0), ir.Constant(int32, 3), ir.Constant(int32, 1)]
        )
        return context.get_dummy_value()

    return signature, codegen


@overload(prefetch, inline="always")
def _prefetch_for_types(array, index):
    if not (isinstance(array, types.Array) and array.layout == "C"):
        raise TypeError(f"prefetch needs a C-contiguous array, got {array}")

    def implementation(array, index):
        _prefetch_element(array, index)

    return implementation
