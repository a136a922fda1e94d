"""Keep numba's on-disk cache of the contact kernels in step with the sub-model sources.

numba checks only the file of a cached function (its modification time and size), not the
files of the functions it inlines (numba documentation, "Cache invalidation"). The contact
kernels inline the composed law and the sub-model formulas from other modules
(fragdem.contact.law, fragdem.contact.submodels): after an edit there, or an upgrade that
changes only those files, numba would load a kernel compiled from the old formulas. So each
kernel module calls :func:`drop_stale` once it has defined its kernels: it compares a digest of
every source file of the contact package with the one written beside the cached kernels, and
when they differ removes that module's cache files, which numba then compiles again."""
from __future__ import annotations

import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def sources_digest() -> str:
    """SHA-256 of the sources of the contact package, in a fixed order."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale(module_name: str, kernel) -> None:
    """Remove the cache files of ``module_name`` (e.g. "kernels") next to ``kernel``'s cache
    when they were made from other contact sources than the present ones."""
    drop_cache_unless(kernel, module_name, f"{module_name}.contact-sources.sha256",
                      sources_digest())


def drop_cache_unless(kernel, module_name: str, stamp_name: str, digest: str) -> None:
    """Remove the cache files ``module_name.*.nbi/nbc`` next to ``kernel``'s cache unless the
    stamp file ``stamp_name`` there holds ``digest``; then write it. (Also used for the compiled
    loop of quiet steps, fragdem.multistep, with a digest of every source it holds.)"""
    cache = getattr(kernel, "_cache", None)
    folder = Path(getattr(cache, "_cache_path", "") or "")
    if not folder.is_dir():
        return
    stamp = folder / stamp_name
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for stale in folder.glob(f"{module_name}.*.nb[ic]"):
            stale.unlink(missing_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass   # a read-only cache: numba itself then does not write there either
