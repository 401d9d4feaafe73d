"""How much memory a computation may take: checked before allocating, never by the kernel."""

from __future__ import annotations

import os

__all__ = ["available_bytes", "human_bytes", "check_memory"]


def available_bytes():
    """Memory available now (MemAvailable of /proc/meminfo), else the physical memory, else
    None when neither can be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def human_bytes(n) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        text = f"{n:.3g}"
        if float(text) < 1000:  # 999.6 is "1 kB", not "1e+03 B"
            return f"{text} {unit}"
        if unit == "TB":
            return f"{n:.0f} {unit}"
        n /= 1000


def check_memory(need_bytes, what, available=None, fraction=0.8):
    """Raise RunTooLargeError naming ``what`` when ``need_bytes`` exceeds ``fraction`` of
    the memory available."""
    from .errors import RunTooLargeError

    avail = available_bytes() if available is None else available
    if avail is not None and need_bytes > fraction * avail:
        raise RunTooLargeError(f"{what}: would need about {human_bytes(need_bytes)} of memory, "
                               f"and {human_bytes(avail)} is available")
