"""A cache-line prefetch hint for numba kernels (LLVM's ``llvm.prefetch`` intrinsic).

``prefetch(array, row, column)`` asks the CPU to start loading the cache line that holds
``array[row, column, 0, ...]`` (``array[row]`` for a 1-d array; ``column`` is then ignored),
with the intent to write it. It loads nothing into a variable and changes no value: results are
the same bit for bit with and without it. LLVM lowers it to ``prefetchw``/``prefetcht0`` on x86
and ``prfm`` on ARM, and drops it on targets without such an instruction. No bounds are
checked: ``row`` and ``column`` must lie in the array (a prefetch of a bad address does not
fault, but it would read a line for nothing).

Used where a kernel walks rows in a scattered order that the hardware prefetchers cannot
guess, e.g. the per-particle wall history of the particles near a plane
(:func:`fragdem.contact.kernels.pair_forces`).
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

# llvm.prefetch(address, rw, locality, cache type): 1 = for a write, 3 = keep in all cache
# levels, 1 = data cache (LLVM Language Reference Manual, 'llvm.prefetch' intrinsic)
_FOR_WRITE = 1
_ALL_LEVELS = 3
_DATA_CACHE = 1


@intrinsic
def prefetch(typingctx, array, row, column):
    if not isinstance(array, types.Array) or not isinstance(row, types.Integer) \
            or not isinstance(column, types.Integer):
        return None
    signature = types.void(array, row, column)

    def codegen(context, builder, sig, args):
        array_type = sig.args[0]
        view = context.make_array(array_type)(context, builder, args[0])
        index_type = context.get_value_type(types.intp)

        def as_index(value, value_type):
            if value.type.width >= 64:
                return value
            if value_type.signed:
                return builder.sext(value, index_type)
            return builder.zext(value, index_type)

        indices = [as_index(args[1], sig.args[1])]
        if array_type.ndim > 1:
            indices.append(as_index(args[2], sig.args[2]))
        indices += [ir.Constant(index_type, 0)] * (array_type.ndim - len(indices))
        pointer = cgutils.get_item_pointer2(
            context, builder, data=view.data, shape=cgutils.unpack_tuple(builder, view.shape),
            strides=cgutils.unpack_tuple(builder, view.strides), layout=array_type.layout,
            inds=indices, wraparound=False)
        byte_pointer = builder.bitcast(pointer, ir.IntType(8).as_pointer())
        int32 = ir.IntType(32)
        function_type = ir.FunctionType(ir.VoidType(), [byte_pointer.type, int32, int32, int32])
        # the name mangled for an i8 pointer, as LLVM 14 (numba 0.59) needs it with typed
        # pointers; newer LLVMs, with opaque pointers, rename it to llvm.prefetch.p0 on load
        function = cgutils.get_or_insert_function(builder.module, function_type,
                                                  "llvm.prefetch.p0i8")
        builder.call(function, [byte_pointer, ir.Constant(int32, _FOR_WRITE),
                                ir.Constant(int32, _ALL_LEVELS), ir.Constant(int32, _DATA_CACHE)])
        return context.get_dummy_value()

    return signature, codegen
