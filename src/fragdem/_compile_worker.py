"""A worker process of fragdem.compile_ahead: compiles the kernel versions it is given into
numba's on-disk cache. ``python -m fragdem._compile_worker PACKAGE_DIR JSON_LIST``, where the
list holds [kernel, argument types] pairs and PACKAGE_DIR is the fragdem the caller runs."""
import json
import sys
from pathlib import Path


def main(package: str, part: str) -> int:
    import fragdem
    from fragdem.compile_ahead import dispatcher, signature
    if Path(fragdem.__file__).resolve().parent != Path(package):
        print(f"this worker imported fragdem from {fragdem.__file__}, not from {package}")
        return 2
    for name, arguments in json.loads(part):
        dispatcher(name).compile(signature(arguments))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
