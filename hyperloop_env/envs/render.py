"""RGB frames of the pod (or the quarter suspension) over the guideway.

``env.render()`` with ``render_mode="rgb_array"`` calls :func:`render_frame`. The
frame is a side view, the pod moving to the right:

* the track profile ``z_t(x)`` over ``x ∈ [X − 5, X + 5]`` m around the pod;
* at each corner the magnet package (primary mass), the secondary suspension
  (spring and damper) and the body, tilted by the pitch;
* per corner, as text: the true air gap [mm], the actuator force F_a and the damper
  force F_d [kN]; as arrows: the same forces on the primary (up = positive);
* the time, speed, pitch and, once an episode has ended, the termination reason.

The view follows the pod: x is relative to its centre, and heights are relative to
the track under it (the random roughness wanders by millimetres over 10 m).

Scales. The horizontal axis is in metres relative to the pod's centre. The vertical
axis is in drawing millimetres: the nominal geometry (air gap h0, magnet, spring and
body heights) is drawn to a fixed size, and every vertical *displacement* (track
z_t, primary z_p, body z_s, hence the pitch) is multiplied by
:data:`DISPLACEMENT_SCALE` (20) so sub-millimetre motion is visible. The drawn gap
therefore exaggerates the true gap's deviation 20 times (near contact a magnet is
drawn resting on the track rather than through it); the printed gap is the true one,
red in the lowest quarter of the range from ``min_gap_m`` to h0. Force arrows are
:data:`FORCE_ARROW_MM_PER_KN` drawing-mm per kN, clipped at :data:`FORCE_ARROW_MAX_MM`.

Speed: the figure is built once per env (kept on ``env._renderer``; not pickled,
rebuilt on demand) and redrawn by blitting the moving artists over a cached
background, a few milliseconds a frame.
"""

from __future__ import annotations

import numpy as np

from hyperloop_env.envs import tasks
from hyperloop_env.model import physics as ph

__all__ = ["render_frame", "PodRenderer", "DISPLACEMENT_SCALE"]

#: vertical displacements (track, magnets, body) are drawn this many times larger than life
DISPLACEMENT_SCALE = 20.0
#: half-width of the track window around the pod [m]
WINDOW_M = 5.0
#: force arrows: drawing-mm per kN, and their longest drawn length [drawing mm]
FORCE_ARROW_MM_PER_KN = 10.0
FORCE_ARROW_MAX_MM = 90.0
#: frame size: (width, height) in pixels
FRAME_PX = (640, 400)

_DPI = 100
_N_TRACK = 201
_MAGNET_H, _SPRING_L, _BODY_H = 30.0, 60.0, 50.0  # nominal drawing heights [mm]
_MAGNET_W = 0.30  # [m]
_Y_LIM = (-120.0, 340.0)
_ZIGZAG = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_ZIGZAG_X = np.array([0.0, 0.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 0.0, 0.0]) * 0.035


class PodRenderer:
    """Cached matplotlib (Agg) figure drawing one env; see the module docstring."""

    def __init__(self, n_corners: int):
        self.n_corners = int(n_corners)
        self.fig = None

    def __reduce__(self):
        # a figure does not survive pickling usefully: rebuild it on the next frame
        return (PodRenderer, (self.n_corners,))

    # ---------------------------------------------------------------- building
    def _build(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon, Rectangle

        n = self.n_corners
        fig = Figure(figsize=(FRAME_PX[0] / _DPI, FRAME_PX[1] / _DPI), dpi=_DPI)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.09, 0.12, 0.89, 0.86))
        ax.set_xlim(-WINDOW_M, WINDOW_M)
        ax.set_ylim(*_Y_LIM)
        ax.set_xlabel("position relative to the pod [m]  (moving →)", fontsize=8)
        ax.set_ylabel(f"height [drawing mm], displacements ×{DISPLACEMENT_SCALE:g}", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
        ax.set_facecolor("#f4f7fb")
        ax.text(0.5, 0.02, "arrows: force on the magnet (red actuator, blue damper)", transform=ax.transAxes,
                fontsize=7, ha="center", color="0.35")

        self.track_x = np.linspace(-WINDOW_M, WINDOW_M, _N_TRACK)
        self._poly = np.empty((_N_TRACK + 2, 2))
        self._poly[:_N_TRACK, 0] = self.track_x
        self._poly[_N_TRACK:, 0] = (WINDOW_M, -WINDOW_M)
        self._poly[_N_TRACK:, 1] = _Y_LIM[0]

        # every artist below is animated: drawn over the cached background each frame
        self.ground = Polygon(self._poly, closed=True, facecolor="#9aa3ad", edgecolor="none", animated=True)
        ax.add_patch(self.ground)
        (self.track_line,) = ax.plot(self.track_x, np.zeros(_N_TRACK), color="#39424c", lw=1.4, animated=True)
        self.body = Polygon(np.zeros((4, 2)), closed=True, facecolor="#4f81bd", edgecolor="#27415e", lw=1.0,
                            animated=True)
        ax.add_patch(self.body)
        self.magnets, self.springs, self.dampers = [], [], []
        for _ in range(n):
            m = Rectangle((0.0, 0.0), _MAGNET_W, _MAGNET_H, facecolor="#c0504d", edgecolor="#6e2523", lw=1.0,
                          animated=True)
            ax.add_patch(m)
            (spring,) = ax.plot([], [], color="#333333", lw=1.0, animated=True)
            (damper,) = ax.plot([], [], color="#333333", lw=3.0, solid_capstyle="butt", animated=True)
            self.magnets.append(m)
            self.springs.append(spring)
            self.dampers.append(damper)
        # forces on the primary, drawn from the magnet's top: actuators (red) left, dampers (blue) right
        z = np.zeros(2 * n)
        self.quiver = ax.quiver(z, z, z, z, angles="xy", scale_units="xy", scale=1.0, width=0.006,
                                color=["#d62728"] * n + ["#1f77b4"] * n, animated=True, zorder=5)

        kw = dict(transform=ax.transAxes, fontsize=8, family="monospace", va="top", animated=True)
        self.corner_names = ("front", "rear") if n == 2 else ("corner",)
        places = ((0.99, "right"), (0.01, "left"))[:n]
        self.corner_text = [ax.text(xa, 0.985, "", ha=ha, **kw) for xa, ha in places]
        self.status_text = ax.text(0.5, 0.985, "", ha="center", **kw)
        self.alert_text = ax.text(0.5, 0.80, "", ha="center", va="top", color="#c00000", fontsize=11,
                                  weight="bold", transform=ax.transAxes, animated=True)
        self.artists = [self.ground, self.track_line, self.body, *self.magnets, *self.springs, *self.dampers,
                        self.quiver, *self.corner_text, self.status_text, self.alert_text]
        self.ax = ax
        self.canvas = canvas
        canvas.draw()
        self.background = canvas.copy_from_bbox(fig.bbox)
        self.fig = fig

    # ---------------------------------------------------------------- drawing
    def draw(self, env) -> np.ndarray:
        """One frame of ``env`` (single PodEnv or QuarterSuspensionEnv) as (H, W, 3) uint8."""
        base = env.unwrapped
        core = base.core
        n = core.n_corners
        if n != self.n_corners:
            raise ValueError(f"this renderer draws {self.n_corners} corner(s), the env has {n}")
        if self.fig is None:
            self._build()

        params = core.params[0]  # per episode (domain randomisation may change the spacing)
        spacing = float(params[ph.P_L]) if n == 2 else 0.0
        h0_mm = 1e3 * float(params[ph.P_H0])
        corner_x = np.array([0.5 * spacing, -0.5 * spacing]) if n == 2 else np.zeros(1)
        half_body = 0.5 * spacing + 0.45
        body_x = np.array([-half_body, half_body])
        # red gap text in the lowest quarter of the working range [min_gap_m, h0]
        near_contact = core.task.min_gap_m + 0.25 * (1e-3 * h0_mm - core.task.min_gap_m)

        k = 1e3 * DISPLACEMENT_SCALE  # metres of displacement -> drawing mm
        X = float(core.states[0, 0]) if n == 2 else float(core.pos[0])
        sig = core.sig[0]
        nc = ph.N_CSIG
        veh = sig[n * nc :]

        z_t = base.track.elevation(X + np.concatenate([self.track_x, corner_x, [0.0]]))
        # the view follows the track height under the pod (the roughness wanders by mm over 10 m)
        y_ref = k * z_t[-1]
        z_corner = k * z_t[_N_TRACK:-1] - y_ref
        track_y = k * z_t[:_N_TRACK] - y_ref
        self._poly[:_N_TRACK, 1] = track_y
        self.ground.set_xy(self._poly)
        self.track_line.set_ydata(track_y)

        qx = np.concatenate([corner_x - 0.09, corner_x + 0.09])
        qy = np.empty(2 * n)
        qv = np.empty(2 * n)
        body_z = np.empty(n)
        for c in range(n):
            o = c * nc
            xc = corner_x[c]
            body_z[c] = float(sig[o + ph.S_BODY_Z])
            # never draw the magnet through the track: near contact the ×20 gap deviation exceeds h0
            mag_bottom = max(h0_mm + k * float(sig[o + ph.S_PRIM_Z]) - y_ref, z_corner[c])
            mag_top = mag_bottom + _MAGNET_H
            length = h0_mm + _MAGNET_H + _SPRING_L + k * body_z[c] - y_ref - mag_top
            self.magnets[c].set_xy((xc - 0.5 * _MAGNET_W, mag_bottom))
            self.springs[c].set_data(xc - 0.06 + _ZIGZAG_X, mag_top + _ZIGZAG * length)
            self.dampers[c].set_data([xc + 0.06, xc + 0.06], [mag_top + 0.2 * length, mag_top + 0.8 * length])
            F_a = float(sig[o + ph.S_ACT])
            F_d = float(sig[o + ph.S_DAMP])
            gap = float(sig[o + ph.S_GAP])
            qy[c] = qy[n + c] = mag_top
            qv[c] = F_a * 1e-3 * FORCE_ARROW_MM_PER_KN
            qv[n + c] = F_d * 1e-3 * FORCE_ARROW_MM_PER_KN
            t = self.corner_text[c]
            t.set_color("#c00000" if gap <= near_contact else "black")
            t.set_text(f"{self.corner_names[c]}\ngap {1e3 * gap:6.2f} mm\n"
                       f"F_a {1e-3 * F_a:+6.2f} kN\nF_d {1e-3 * F_d:+6.2f} kN")
        # the body is a rigid line through the corner heights, so the (exaggerated) pitch shows
        if n == 2:
            zb = body_z[1] + (body_z[0] - body_z[1]) / spacing * (body_x + 0.5 * spacing)
        else:
            zb = np.full(2, body_z[0])
        yb = h0_mm + _MAGNET_H + _SPRING_L + k * zb - y_ref
        self.body.set_xy(np.array([[body_x[0], yb[0]], [body_x[1], yb[1]],
                                   [body_x[1], yb[1] + _BODY_H], [body_x[0], yb[0] + _BODY_H]]))
        self.quiver.set_offsets(np.column_stack([qx, qy]))
        self.quiver.set_UVC(np.zeros(2 * n), np.clip(qv, -FORCE_ARROW_MAX_MM, FORCE_ARROW_MAX_MM))
        pitch = f"pitch {np.degrees(float(veh[0])):+7.4f}°   " if n == 2 else ""
        self.status_text.set_text(
            f"t {float(core.time_s[0]):6.3f} s   V {float(veh[2]):6.1f} m/s\n{pitch}{base.track.name}"
        )
        reason = tasks.TERMINATION_REASONS.get(int(core.status[0]))
        self.alert_text.set_text(f"terminated: {reason}" if reason else "")

        canvas = self.canvas
        canvas.restore_region(self.background)
        for a in self.artists:
            self.ax.draw_artist(a)
        canvas.blit(self.fig.bbox)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def render_frame(env) -> np.ndarray:
    """RGB frame of a single env (``PodEnv`` or ``QuarterSuspensionEnv``, wrapped or not).

    Returns
    -------
    frame : ndarray (400, 640, 3) uint8
    """
    base = env.unwrapped
    r = getattr(base, "_renderer", None)
    if not isinstance(r, PodRenderer) or r.n_corners != base.core.n_corners:
        r = PodRenderer(base.core.n_corners)
        base._renderer = r
    return r.draw(base)
