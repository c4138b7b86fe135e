"""Memory guard: refuse up front what would not fit in this machine's memory."""

from __future__ import annotations

import os
import sys

from .errors import ParameterError

#: Bytes held per wedge through meshing and VTU export with quality data (nodes,
#: wedges, faces, metrics, report): peak RSS over wedges on the NIOSH case,
#: 5 layers (benchmarks/bench_mesh.py --grids 0.25: 577 MB for 1.12 M wedges,
#: start-up included), rounded up.
BYTES_PER_WEDGE = 550
#: Bytes per wedge of the multi-zone CFD mesh (mesher.stack) through meshing
#: and Fluent export: peak RSS over wedges of the paper's case refined 3 to
#: 3.45 times (benchmarks/bench_cfd.py: 1651 MiB for 6.86 M and 2358 MiB for
#: 10.34 M wedges, 239 to 252 bytes each), with a margin for cases whose
#: repair leaves more out (the estimate counts the columns before it).
CFD_BYTES_PER_WEDGE = 400
#: Bytes per lattice node during ray casting and column selection.
BYTES_PER_LATTICE_NODE = 200


def available_memory_bytes() -> int:
    """Memory the kernel says is available now (MemAvailable), or 8 GiB if unknown."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 8 * 1024 ** 3


def check_memory(n_bytes: float, what: str) -> None:
    """Raise :class:`ParameterError` if ``n_bytes`` exceed 80 % of available memory."""
    available = available_memory_bytes()
    if n_bytes > 0.8 * available:
        raise ParameterError(
            f"{what} needs about {n_bytes / 1024 ** 3:.1f} GiB of memory but "
            f"{available / 1024 ** 3:.1f} GiB are available; use a coarser grid or fewer layers"
        )


def prefer_small_pages() -> None:
    """Ask numpy not to back new arrays with transparent huge pages.

    numpy advises the kernel to use 2 MB pages for large arrays. On virtual
    machines a huge-page fault can be slow: here the first 400 MB of new
    arrays took 1.4 s with the advice and 0.2 s without, and the three-zone
    mesh of 3.5 M wedges took 17 s instead of 13. The command line and the
    application call this before numpy is imported (numpy reads
    ``NUMPY_MADVISE_HUGEPAGE`` once, on import); a value the user has set wins.
    """
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"
    numpy = sys.modules.get("numpy")
    if numpy is not None:
        # Already imported: numpy's own switch (what the variable sets on import).
        switch = getattr(getattr(getattr(numpy, "_core", None), "multiarray", None), "_set_madvise_hugepage", None)
        if switch is not None:
            switch(False)
