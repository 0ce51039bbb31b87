"""An animation of a recorded swim (``eelsim animate``): the body with its elliptic sections in a 3-D
view that follows it, beside a top view (x_w–y_w) and a side view (x_w–z_w) of the whole swim, with
the head's path and the time.

The body at each frame is placed from the recorded head pose and Θ(t) through the model's
kinematics (:class:`~eelsim.viz.figures.body.BodyMesh`), with the model's lengths and section
semi-axes stored in ``results.npz``. Frames are drawn on one Agg figure. Pillow writes the GIF as
matplotlib's ``PillowWriter`` does, except that each frame is reduced to a 256-colour palette as it
is drawn (``PillowWriter`` keeps every frame as RGBA: 200 frames of 800 × 448 px would hold 290 MB);
an ``.mp4`` goes through the ffmpeg of ``imageio-ffmpeg`` (the ``video`` extra). The file is written
atomically and kept under a size cap by lowering the resolution, then the number of frames.
"""

from __future__ import annotations

import io as _io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..errors import EelsimError
from ..io.atomic import publish, remove_orphans, temp_name, write_bytes
from .figures.body import body_mesh

__all__ = ["animate", "save_frame", "frame_rgb", "MissingExtraError", "FORMATS", "MAX_FRAMES", "MAX_MB", "MIN_DPI"]

FORMATS = (".gif", ".mp4")
MAX_FRAMES = 200  # default caps: frames and file size
MAX_MB = 10.0
DPI, MIN_DPI = 80, 40  # pixels per inch of the 10 × 5.6 in figure, first and lowest tried
PROBE_FRAMES = 6  # frames drawn to estimate the file's size per frame
BLOCK = 16  # frame sizes are multiples of 16 px (what H.264 encoders want; harmless for a GIF)
LIGHT = np.array([-0.4, -0.5, 0.77])  # the 3-D view's light, from above
HEAD_RGB, MODULE_RGB = np.array([0.85, 0.37, 0.0]), np.array([[0.12, 0.47, 0.71], [0.55, 0.72, 0.86]])


class MissingExtraError(EelsimError, ImportError):
    """An optional dependency of eelsim is not installed (the message names the extra)."""


class AnimationError(EelsimError, RuntimeError):
    """The encoder failed, or what it wrote does not read back as a whole file; nothing is published."""


def _colors(face_body):
    """Per face: the head orange, the modules alternating two blues (so the modules can be counted)."""
    base = MODULE_RGB[(face_body - 1) % 2]
    base[face_body == 0] = HEAD_RGB
    return base


def _shade(verts, base):
    """Lambert shading of the quads ``verts`` (F, 4, 3): the normal from the diagonals (also of a quad
    folded into a triangle), both sides lit."""
    n = np.cross(verts[:, 2] - verts[:, 0], verts[:, 3] - verts[:, 1])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    light = np.abs(n @ (LIGHT / np.linalg.norm(LIGHT)))
    return np.clip(base * (0.35 + 0.65 * light[:, None]), 0.0, 1.0)


class _Scene:
    """The figure and its artists, updated in place frame by frame."""

    def __init__(self, d, idx, dpi):
        from matplotlib.collections import PolyCollection
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.d, self.idx, self.mesh = d, idx, body_mesh(d, around=14)
        self.verts = np.stack([self.mesh.vertices(i) for i in idx])  # (frames, V, 3)
        self.base = _colors(self.mesh.face_body)
        w, h = (BLOCK * max(1, round(s * dpi / BLOCK)) for s in (10.0, 5.6))
        self.fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        FigureCanvasAgg(self.fig)
        gs = self.fig.add_gridspec(2, 2, width_ratios=(1.15, 1.0), left=0.02, right=0.98, bottom=0.09, top=0.9,
                                   wspace=0.12, hspace=0.35)
        self.ax3 = self.fig.add_subplot(gs[:, 0], projection="3d")
        self.top, self.side = self.fig.add_subplot(gs[0, 1]), self.fig.add_subplot(gs[1, 1])
        p = d["head_position"]
        self.half = 0.55 * float(np.sum(d["lengths"]))  # the 3-D view: a cube of the body's length
        self.body3 = Poly3DCollection([], edgecolor="none")
        self.ax3.add_collection3d(self.body3)
        (self.path3,) = self.ax3.plot([], [], [], color="0.3", lw=1.0)
        self.ax3.set_box_aspect((1, 1, 1))
        self.ax3.set(xlabel="x_w [m]", ylabel="y_w [m]", zlabel="z_w [m]")
        self.ax3.view_init(elev=22, azim=-60)
        for axis in (self.ax3.xaxis, self.ax3.yaxis, self.ax3.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        self.ax3.tick_params(labelsize="small")
        self.flat = []
        for ax, j, name in ((self.top, 1, "top view (x_w–y_w)"), (self.side, 2, "side view (x_w–z_w)")):
            ax.plot(p[:, 0], p[:, j], color="0.6", lw=0.8)
            (trace,) = ax.plot([], [], color="C3", lw=1.2)
            poly = PolyCollection([], facecolor=HEAD_RGB, edgecolor="none")
            ax.add_collection(poly)
            lo, hi = self.verts.min(axis=(0, 1)), self.verts.max(axis=(0, 1))
            pad = 0.05 * max(hi[0] - lo[0], 1e-3)
            ax.update_datalim([[lo[0] - pad, lo[j] - pad], [hi[0] + pad, hi[j] + pad]])  # every frame's body
            ax.autoscale_view()
            ax.set_aspect("equal", adjustable="datalim")
            ax.set(title=name, xlabel="x_w [m]", ylabel=f"{'yz'[j - 1]}_w [m]")
            ax.grid(alpha=0.3)
            self.flat.append((poly, trace, j))
        self.text = self.fig.suptitle("")

    def draw(self, f):
        """Frame ``f``: the body, the path so far and the time."""
        i, v = self.idx[f], self.verts[f]
        quads = v[self.mesh.quads]
        self.body3.set_verts(quads)
        self.body3.set_facecolor(_shade(quads, self.base))
        c = v.mean(axis=0)
        h = self.half
        path = np.array(self.d["head_position"][: i + 1], dtype=float)
        far = np.any(np.abs(path - c) > h, axis=1)
        path[far] = np.nan  # the path outside the view's cube is not drawn
        self.path3.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
        self.ax3.set(xlim=(c[0] - h, c[0] + h), ylim=(c[1] - h, c[1] + h), zlim=(c[2] - h, c[2] + h))
        for poly, trace, j in self.flat:
            poly.set_verts(quads[:, :, [0, j]])
            poly.set_facecolor(np.where(self.mesh.face_body[:, None] == 0, HEAD_RGB, MODULE_RGB[0]))
            trace.set_data(self.d["head_position"][: i + 1, 0], self.d["head_position"][: i + 1, j])
        self.text.set_text(f"t = {self.d['time'][i]:7.2f} s   (nose O_0 in orange; the head's path)")

    def rgb(self, f) -> np.ndarray:
        self.draw(f)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def _gif(scene, frames, fps, bar) -> bytes:
    from PIL import Image

    images = []
    for f in frames:
        images.append(Image.fromarray(scene.rgb(f)).quantize(colors=256, method=Image.Quantize.MEDIANCUT))
        bar.update(1)
    buf = _io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return buf.getvalue()


def _mp4(scene, frames, fps, bar, path) -> Path:
    """The frames encoded by ffmpeg (H.264, yuv420p) into a temporary beside ``path``, returned once ffmpeg
    exited 0 and the file reads back as a whole MP4 (:func:`_whole_mp4`); else AnimationError with
    ffmpeg's own message (a full disk: "Error writing trailer … No space left on device")."""
    import subprocess
    import tempfile

    exe = _ffmpeg().get_ffmpeg_exe()
    h, w = scene.rgb(frames[0]).shape[:2]
    W, H = -(-w // BLOCK) * BLOCK, -(-h // BLOCK) * BLOCK  # H.264 wants sizes in whole macro blocks
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / temp_name(path.name)  # ends in .tmp: the container is named to ffmpeg
    cmd = [exe, "-y", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}", "-pix_fmt", "rgb24",
           "-r", f"{fps:.6g}", "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p",
           *(["-vf", f"scale={W}:{H}"] if (W, H) != (w, h) else []), "-v", "error", "-f", "mp4", str(tmp)]
    with tempfile.TemporaryFile() as log:  # ffmpeg's stderr: a file, so a chatty ffmpeg cannot block on a pipe
        p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log)
        try:
            try:
                for f in frames:
                    p.stdin.write(np.ascontiguousarray(scene.rgb(f)).tobytes())
                    bar.update(1)
            except BrokenPipeError:  # ffmpeg stopped early: its exit status and message say why
                pass
            finally:
                try:
                    p.stdin.close()
                except BrokenPipeError:
                    pass
            code = p.wait()
            log.seek(0)
            said = " ".join(log.read().decode("utf-8", "replace").split())[-400:]
            if code != 0:
                raise AnimationError(f"{path}: ffmpeg failed (exit {code}): {said or 'no message'}")
            _whole_mp4(tmp, path)
            return tmp
        except BaseException:
            if p.poll() is None:
                p.kill()
                p.wait()
            tmp.unlink(missing_ok=True)
            raise


def _whole_mp4(tmp: Path, path: Path) -> None:
    """The file read back: its top-level boxes tile it exactly, the first is ``ftyp`` and ``moov`` (the
    index ffmpeg writes last) and ``mdat`` are there; else AnimationError (a truncated or half-written
    file)."""
    size, seen, at = tmp.stat().st_size, [], 0
    with open(tmp, "rb") as fh:
        while at < size:
            fh.seek(at)
            head = fh.read(16)
            if len(head) < 8:
                break
            n, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if n == 1 and len(head) == 16:
                n = int.from_bytes(head[8:16], "big")
            if n < 8:
                break
            seen.append(kind)
            at += n
    if at != size or not seen or seen[0] != b"ftyp" or b"moov" not in seen or b"mdat" not in seen:
        raise AnimationError(f"{path}: the encoded file does not read back as a whole MP4 (boxes "
                             f"{[k.decode('latin-1') for k in seen]}, {at} of {size} bytes)")


def _ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise MissingExtraError("writing an .mp4 needs imageio-ffmpeg: pip install 'eelsim[video]' "
                                "(or write a .gif)") from None
    return imageio_ffmpeg


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _render(d, path, idx, dpi, fps, progress):
    """Write the frames ``idx`` at ``dpi``; returns (bytes of a GIF, or the temporary .mp4 path), size."""
    scene = _Scene(d, idx, dpi)
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(idx), unit="frame", desc="animating")
    else:
        bar = _NoBar()
    try:
        if path.suffix.lower() == ".gif":
            data = _gif(scene, range(len(idx)), fps, bar)
            return data, len(data)
        tmp = _mp4(scene, range(len(idx)), fps, bar, path)
        return tmp, tmp.stat().st_size
    finally:
        bar.close()


def _frames(n_samples, frames):
    return np.unique(np.linspace(0, n_samples - 1, min(frames, n_samples)).round().astype(int))


def animate(results, out, *, frames: int = MAX_FRAMES, max_mb: float = MAX_MB, fps: float | None = None,
            progress: bool = True, replace: bool = True) -> Path:
    """Write the animation of a swim to ``out`` (``.gif``, or ``.mp4`` with the ``video`` extra).

    Parameters
    ----------
    results : path of a ``results.npz``, or the dict of :func:`eelsim.io.load_arrays`.
    out : path ending in .gif or .mp4; written atomically (replaced if it exists).
    frames : int ≥ 2  at most this many frames, evenly spaced over the recorded samples.
    max_mb : float > 0  size cap [MB]: the resolution is lowered (down to :data:`MIN_DPI` dpi), then the
        number of frames, until the file fits.
    fps : frames per second (default: real time, between 2 and 30 frames per second).
    progress : a tqdm bar over the frames.
    replace : bool  replace an existing ``out`` (else :class:`eelsim.io.outputs.OutputExistsError`); a
        symlink, FIFO or device at ``out`` is refused, never replaced.

    Raises
    ------
    ValueError  a bad argument (named), or a results file eelsim cannot read.
    MissingExtraError  an .mp4 without imageio-ffmpeg.
    AnimationError  ffmpeg failed (its message, e.g. a full disk), or its file does not read back whole.
    """
    from ..io.results import load_arrays

    path = Path(out)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"out: expected a file name ending in .gif or .mp4, got {str(out)!r}")
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise ValueError(f"frames: expected an integer ≥ 2, got {frames!r}")
    if not 0 < max_mb < float("inf"):
        raise ValueError(f"max_mb: expected a finite number of megabytes > 0, got {max_mb!r}")
    if fps is not None and not 0 < fps <= 100:
        raise ValueError(f"fps: expected a number of frames per second in (0, 100], got {fps!r}")
    if path.suffix.lower() == ".mp4":
        _ffmpeg()  # before any work
    from ..io.outputs import check_output

    check_output(path, replace=True, option="out")  # a link, FIFO or directory at out: before any work
    remove_orphans(path.parent)  # the temporaries of an animate that was killed
    d = load_arrays(results, mmap=True) if not isinstance(results, dict) else results
    t = np.asarray(d["time"])
    cap = max_mb * 1e6
    idx = _frames(t.size, frames)
    duration = float(t[-1] - t[0])

    def rate(idx):  # real time unless fps is given
        return fps or float(np.clip((len(idx) - 1) / duration if duration > 0 else 10.0, 2.0, 30.0))

    # estimate the size per frame from a few frames, then fit the cap: dpi first, then frames
    probe = None
    if len(idx) > PROBE_FRAMES:
        probe, _ = _render(d, path, idx[_frames(len(idx), PROBE_FRAMES)], DPI, rate(idx), False)
    dpi = DPI
    if probe is not None:
        size = len(probe) if isinstance(probe, bytes) else _pop(probe)
        need = 1.15 * size / PROBE_FRAMES * len(idx)  # 15 %: frames differ in detail
        if need > cap:
            dpi = max(MIN_DPI, int(DPI * np.sqrt(cap / need)))
            keep = cap / (need * (dpi / DPI) ** 2)
            if keep < 1:
                idx = idx[_frames(len(idx), max(2, int(len(idx) * keep)))]
    for _ in range(4):
        data, size = _render(d, path, idx, dpi, rate(idx), progress)
        if size <= cap:
            break
        if isinstance(data, Path):
            data.unlink(missing_ok=True)
        if len(idx) <= 2:
            raise ValueError(f"max_mb: even 2 frames at {dpi} dpi take {size / 1e6:.3g} MB > {max_mb:g} MB")
        idx = idx[_frames(len(idx), max(2, int(len(idx) * 0.9 * cap / size)))]
    else:
        if isinstance(data, Path):
            data.unlink(missing_ok=True)
        raise ValueError(f"max_mb: could not fit the animation in {max_mb:g} MB")
    if isinstance(data, bytes):
        return write_bytes(path, data, replace=replace)
    publish(data, path, replace=replace)
    return path


def frame_rgb(d: dict, i: int, dpi: int = 80) -> np.ndarray:
    """Sample i of the results arrays ``d`` drawn as a frame of the animation, (H, W, 3) uint8 (the RL env's
    ``render``)."""
    scene = _Scene(d, np.array([i]), dpi)
    try:
        return scene.rgb(0)
    finally:
        scene.fig.clear()


def save_frame(results, out, *, time: float | None = None, dpi: int = 100) -> Path:
    """Write one frame of the animation, at the recorded sample nearest ``time`` (default: the last),
    as a PNG (atomically)."""
    from ..io.results import load_arrays

    d = load_arrays(results, mmap=True) if not isinstance(results, dict) else results
    t = np.asarray(d["time"])
    i = t.size - 1 if time is None else int(np.argmin(np.abs(t - time)))
    scene = _Scene(d, np.array([i]), dpi)
    scene.draw(0)
    buf = _io.BytesIO()
    scene.fig.savefig(buf, format="png", dpi=dpi)
    return write_bytes(out, buf.getvalue())


def _pop(tmp: Path) -> int:
    size = tmp.stat().st_size
    tmp.unlink(missing_ok=True)
    return size
