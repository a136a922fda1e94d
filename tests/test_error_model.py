"""Every numba-jitted function of fragdem is compiled with ``error_model="numpy"``.

With numba's default error model ("python") a division may raise ZeroDivisionError, and the
raise path keeps the reference counts of the arrays a function handles alive: numba then
cannot prune the increments and decrements of the counts around an inlined helper that takes
arrays, and does one atomic increment and decrement per array per call, inside the loop.
Measured with numba 0.68.1 on a 2-core AMD EPYC host: the serial loop of
``initial_integrate_and_displacement`` (its inlined helper takes 12 arrays) took 70 us per
call for 500 particles instead of 3.8 us, and a step of the compiled loop of 500 spheres
(``fragdem.multistep.advance_quiet_steps``) 123-147 us instead of 58-67 us
(docs/performance.md). The numpy error model divides by zero to inf or nan (the stability
guard and the finite checks of the state catch those) and never raises, so nothing holds
the counts."""
import ast
import pathlib

import fragdem
from helpers import jit_functions

SOURCE = pathlib.Path(fragdem.__file__).parent


def _error_model(decorator_source):
    call = ast.parse(decorator_source, mode="eval").body
    if not isinstance(call, ast.Call):
        return None
    for keyword in call.keywords:
        if keyword.arg == "error_model":
            return ast.literal_eval(keyword.value)
    return None


def test_every_jitted_function_uses_the_numpy_error_model():
    decorators = [(path, node.lineno, text) for entries in jit_functions().values()
                  for path, text, node in entries]
    assert len(decorators) >= 100, "the scan no longer finds fragdem's kernels"
    offenders = [f"{path.relative_to(SOURCE)}:{line} @{text}"
                 for path, line, text in decorators if _error_model(text) != "numpy"]
    assert not offenders, ('jitted functions without error_model="numpy" (see this '
                           "module's docstring):\n" + "\n".join(offenders))


def test_the_numpy_error_model_keeps_reference_counting_out_of_a_loop():
    """The cause itself, on a small loop compiled here: with the python error model the loop
    over an inlined helper that takes arrays counts references, with the numpy model not."""
    import numpy as np
    from numba import njit

    @njit(inline="always")
    def scaled_into(a, source, target, factor):
        target[a] = source[a] / factor
        return target[a]

    def loop(source, target, factor):
        largest = 0.0
        for a in range(source.shape[0]):
            largest = max(largest, scaled_into(a, source, target, factor))
        return largest

    source = np.arange(4.0)
    counted = {}
    for model in ("python", "numpy"):
        compiled = njit(error_model=model)(loop)
        assert compiled(source, np.zeros(4), 2.0) == 1.5
        machine_code = next(iter(compiled.inspect_llvm().values()))
        counted[model] = machine_code.count("call void @NRT_incref")
    assert counted["numpy"] == 0, counted
    assert counted["python"] > 0, ("numba no longer counts references here with the python "
                                   f"error model ({counted}): the first test may be relaxed")
