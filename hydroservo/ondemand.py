"""Core libraries built on demand: a model the installed core does not hold, or holds as older sources.

A controller registered since the install (a new folder of ``fmus/controller``, or one a test
defines), or a model whose C file changed since, is compiled into a library of that one model,
once per content, into :func:`cache_dir`; the in-process studies and the tests then load it with
:mod:`hydroservo.core` as they load the installed core.  No reinstall is needed.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from .core import Library, library, load


def cache_dir() -> Path:
    """Where the libraries built on demand are kept (``$HYDROSERVO_CACHE/core`` or ~/.cache/hydroservo/core).

    Returns
    -------
    pathlib.Path
    """
    root = os.environ.get("HYDROSERVO_CACHE") or Path.home() / ".cache" / "hydroservo"
    return Path(root) / "core"


def library_for(spec) -> Library:
    """A core library holding the model ``spec`` as its sources are now.

    This package's library when it was built from the same sources (its digest of the model is
    :func:`hydroservo.sources.model_digest`); else a library of that one model, compiled once per
    content into :func:`cache_dir` (a controller registered since the install, or a C file changed
    since: no reinstall is needed).

    Returns
    -------
    Library
    """
    from . import sources
    wanted = sources.model_digest(spec)
    try:
        installed = library()
    except FileNotFoundError:
        installed = None
    if installed is not None and installed.digests.get(spec.name) == wanted:
        return installed
    return _built(spec.name, wanted, spec)


_BUILT: dict = {}
#: What a cached library holds beyond its model's sources (2: its generated laws listed too).
CACHE_LAYOUT = 2


def _built(name: str, digest: str, spec) -> Library:
    if digest in _BUILT:
        return _BUILT[digest]
    from . import sources
    folder = cache_dir() / f"{name}-{digest[:16]}-{CACHE_LAYOUT}"
    path = folder / f"lib{name.lower()}.so"
    if not path.is_file():
        tmp = cache_dir() / f".{name}-{digest[:16]}.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        files = sources.model_sources(spec, laws=sources.laws_of([spec]), digests=True)  # its laws for the tests
        c_files = sources.write_sources(tmp / "sources", files)
        sources.compile_library(tmp / "sources", c_files, tmp / path.name, sources.PLATFORMS["linux64"],
                                flags=sources.LIBRARY)
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            tmp.rename(folder)
        except OSError:  # another process was faster: its library is the same
            shutil.rmtree(tmp, ignore_errors=True)
    _BUILT[digest] = load(str(path))
    return _BUILT[digest]
