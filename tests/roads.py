"""Roads written for the tests: a hairpin that passes near itself."""
import numpy as np

__all__ = ["hairpin_csv"]


def hairpin_csv(folder, radius: float, spacing: float = 1.0, leg: float = 300.0, bend_points: int = 12):
    """A CSV track: out along y = 0 for ``leg`` metres, a half circle of ``radius``, back along y = 2 radius."""
    n = int(round(leg / spacing))
    out = np.column_stack([np.arange(n) * spacing, np.zeros(n)])
    phi = np.linspace(-np.pi / 2, np.pi / 2, bend_points)[1:-1]
    bend = np.column_stack([leg + radius * np.cos(phi), radius + radius * np.sin(phi)])
    back = np.column_stack([leg - np.arange(n) * spacing, np.full(n, 2.0 * radius)])
    track = folder / "hairpin.csv"
    np.savetxt(track, np.vstack([out, bend, back]), delimiter=",", header="x,y", comments="")
    return track
