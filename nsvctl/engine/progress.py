"""Progress bars for long runs (tqdm), or a silent stand-in when they are off."""

__all__ = ["progress_bar"]


class _Silent:
    def update(self, n):
        pass

    def close(self):
        pass


def progress_bar(total, enabled, desc, unit):
    """A tqdm bar (rate and ETA) with ``update(n)``/``close()``, or a silent one."""
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True)
