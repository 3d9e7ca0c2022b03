"""Robot models: revolute DH arms read from TOML, forward kinematics, chain points, grasp segments.

One transform builder serves numpy (batched numbers) and sympy (symbols c_j, s_j), so the
polynomial systems and the numeric forward kinematics cannot drift apart.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError

CONVENTIONS = ("standard", "modified")
_TOP_KEYS = {"name", "convention", "planar", "source", "joints", "tool"}
_JOINT_KEYS = {"alpha_deg", "a", "d", "offset_deg", "min_deg", "max_deg"}
_JOINT_REQUIRED = ("alpha_deg", "a", "d", "min_deg", "max_deg")
_TOOL_KEYS = {"alpha_deg", "a", "d", "theta_deg"}


@dataclass(frozen=True)
class Joint:
    alpha_deg: float
    a: float
    d: float
    min_deg: float
    max_deg: float
    offset_deg: float = 0.0


@dataclass(frozen=True)
class Tool:
    alpha_deg: float
    a: float
    d: float
    theta_deg: float = 0.0


@dataclass(frozen=True)
class Segment:
    """A straight grasp chord on body ``body`` (1-based), from chain point ``start`` to ``end``.

    ``label`` is the joint number as text, or ``"tool"`` for the tool segment; ``end`` is
    the chain-point index, or -1 for the end effector.
    """

    label: str
    body: int
    start: int
    end: int
    length: float


@dataclass(frozen=True)
class Robot:
    name: str
    convention: str
    planar: bool
    joints: tuple[Joint, ...]
    tool: Tool | None = None
    source: str = ""

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def dim(self) -> int:
        return 2 if self.planar else 3

    @property
    def limits_rad(self) -> np.ndarray:
        return np.radians([[j.min_deg, j.max_deg] for j in self.joints])

    @property
    def offsets_rad(self) -> np.ndarray:
        return np.radians([j.offset_deg for j in self.joints])

    def digest_fields(self) -> dict:
        """Everything that determines the kinematics (not the name or provenance)."""
        return {
            "convention": self.convention,
            "planar": self.planar,
            "joints": [vars(j) for j in self.joints],
            "tool": vars(self.tool) if self.tool else None,
        }

    # ---- kinematics shared by numpy and sympy -------------------------------------------
    def frames_cs(self, c, s, lib):
        """Cumulative frames (as 4x4 nested lists) for cos/sin of every θ_j.

        Returns the list of frames 1..n and the tool frame (or None).
        """
        frames, current = [], _identity()
        for joint, cj, sj in zip(self.joints, c, s):
            current = _matmul(current, _row(self.convention, joint.alpha_deg, joint.a, joint.d, cj, sj, lib))
            frames.append(current)
        tool_frame = None
        if self.tool is not None:
            ct, st = lib.cos_deg(self.tool.theta_deg), lib.sin_deg(self.tool.theta_deg)
            tool_frame = _matmul(current, _row(self.convention, self.tool.alpha_deg, self.tool.a, self.tool.d, ct, st, lib))
        return frames, tool_frame

    def points_cs(self, c, s, lib):
        """Chain points A_1..A_{n+1} and the end effector, each as a 3-list of coordinates."""
        frames, tool_frame = self.frames_cs(c, s, lib)
        zero = lib.zero
        base_origin = [zero, zero, zero]
        if self.convention == "standard":
            chain = [base_origin] + [_origin(f) for f in frames]
        else:
            chain = [_origin_back(f, lib.const(j.d)) for f, j in zip(frames, self.joints)]
            chain.append(_origin_back(tool_frame, lib.const(self.tool.d)) if tool_frame is not None else _origin(frames[-1]))
        end_effector = _origin(tool_frame if tool_frame is not None else frames[-1])
        return chain, end_effector

    # ---- numeric ------------------------------------------------------------------------
    def chain_points(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Chain points (..., n+1, dim) and end effector (..., dim) at joint angles q (radians)."""
        q = np.asarray(q, dtype=float)
        theta = q + self.offsets_rad
        c, s = np.cos(theta), np.sin(theta)
        chain, ee = self.points_cs([c[..., j] for j in range(self.n)], [s[..., j] for j in range(self.n)], _NUMPY)
        shape = q.shape[:-1]
        chain_arr = np.stack([np.stack([np.broadcast_to(v, shape) for v in p], -1) for p in chain], -2)
        ee_arr = np.stack([np.broadcast_to(v, shape) for v in ee], -1)
        return chain_arr[..., : self.dim], ee_arr[..., : self.dim]

    def fk(self, q) -> np.ndarray:
        return self.chain_points(q)[1]

    @cache  # noqa: B019 (robots are immutable and few)
    def segments(self) -> tuple[Segment, ...]:
        """Non-zero grasp segments: k = A_k -> A_{k+1} on body k, and the tool segment on body n."""
        chain, ee = self.chain_points(np.zeros(self.n))
        out = []
        for k in range(1, self.n + 1):
            length = float(np.linalg.norm(chain[k] - chain[k - 1]))
            if length > 1e-12:
                out.append(Segment(str(k), k, k - 1, k, length))
        tool_length = float(np.linalg.norm(ee - chain[self.n]))
        if tool_length > 1e-12:
            out.append(Segment("tool", self.n, self.n, -1, tool_length))
        return tuple(out)

    def segment(self, label) -> Segment:
        label = str(label)
        for seg in self.segments():
            if seg.label == label:
                return seg
        valid = ", ".join(s.label for s in self.segments())
        if label.isdigit() and 1 <= int(label) <= self.n:
            raise InputError("segment", label, f"joint {label} of {self.name} has no graspable segment (zero length); graspable: {valid}")
        raise InputError("segment", label, f"no such segment on {self.name}; graspable: {valid}")

    def joint_axis(self, k: int, q) -> tuple[np.ndarray, np.ndarray]:
        """A point on joint k's axis (A_k) and its unit direction, in base coordinates, at q."""
        theta = np.asarray(q, dtype=float) + self.offsets_rad
        frames, _ = self.frames_cs(list(np.cos(theta)), list(np.sin(theta)), _NUMPY)
        frame = frames[k - 1] if self.convention == "modified" else (frames[k - 2] if k > 1 else _identity())
        chain, _ = self.points_cs(list(np.cos(theta)), list(np.sin(theta)), _NUMPY)
        return np.array(chain[k - 1], dtype=float), np.array([frame[i][2] for i in range(3)], dtype=float)

    def grasp_point(self, segment: Segment, a, chain, ee):
        """P(a) = start + a (end - start) from chain points (..., n+1, dim) and end effector."""
        start = chain[..., segment.start, :]
        end = ee if segment.end < 0 else chain[..., segment.end, :]
        return start + np.asarray(a)[..., None] * (end - start)

    @cache  # noqa: B019
    def holds_nothing(self, segment: Segment, a: float) -> bool:
        """True when P(a) lies on the failed joint's axis: a grasp there cannot stop it swinging."""
        q = np.zeros(self.n)
        chain, ee = self.chain_points(q)
        point = self.grasp_point(segment, np.float64(a), chain, ee)
        axis_point, axis_dir = self.joint_axis(segment.body, q)
        rel = np.zeros(3)
        rel[: self.dim] = point - axis_point[: self.dim]
        return float(np.linalg.norm(np.cross(rel, axis_dir))) <= 1e-12 * max(1.0, segment.length)

    @cache  # noqa: B019
    def reach(self) -> float:
        """A rigorous upper bound on |end effector| (triangle inequality over the chain)."""
        chain, ee = self.chain_points(np.zeros(self.n))
        pts = np.vstack([chain, ee[None]])
        return float(np.linalg.norm(pts[0]) + np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


# ---- transform algebra on nested lists (works for numpy arrays and sympy expressions) ------
def _identity():
    return [[1 if i == j else 0 for j in range(4)] for i in range(4)]


def _matmul(A, B):
    return [[_dot4(A[i], [B[k][j] for k in range(4)]) for j in range(4)] for i in range(4)]


def _dot4(row, col):
    total = 0
    for x, y in zip(row, col):
        if _is_zero(x) or _is_zero(y):
            continue
        total = total + (y if _is_one(x) else x if _is_one(y) else x * y)
    return total


def _is_zero(v):
    return isinstance(v, (int, float)) and v == 0 or getattr(v, "is_zero", False) is True


def _is_one(v):
    return isinstance(v, (int, float)) and v == 1 or (getattr(v, "is_number", False) and v == 1)


def _row(convention, alpha_deg, a, d, ct, st, lib):
    ca, sa = lib.cos_deg(alpha_deg), lib.sin_deg(alpha_deg)
    a, d = lib.const(a), lib.const(d)
    if convention == "standard":  # Rz(θ) Tz(d) Tx(a) Rx(α)
        return [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    # modified (Craig): Rx(α) Tx(a) Rz(θ) Tz(d)
    return [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]]


def _origin(frame):
    return [frame[i][3] for i in range(3)]


def _origin_back(frame, d):
    """Frame origin moved back by d along its z axis (where the common normal meets the axis)."""
    if d == 0:
        return _origin(frame)
    return [frame[i][3] - frame[i][2] * d for i in range(3)]


class _NumpyLib:
    zero = 0.0

    @staticmethod
    def cos_deg(x):
        return _exact_trig(x)[0]

    @staticmethod
    def sin_deg(x):
        return _exact_trig(x)[1]

    @staticmethod
    def const(x):
        return float(x)


def _exact_trig(deg):
    """cos/sin of degrees, exact at multiples of 90° (no 6e-17 residue in the polynomials)."""
    r = float(deg) % 360.0
    exact = {0.0: (1.0, 0.0), 90.0: (0.0, 1.0), 180.0: (-1.0, 0.0), 270.0: (0.0, -1.0)}
    if r in exact:
        return exact[r]
    return math.cos(math.radians(deg)), math.sin(math.radians(deg))


_NUMPY = _NumpyLib()


# ---- files -------------------------------------------------------------------------------
def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("coopws.data.robots").iterdir() if p.name.endswith(".toml"))


def load_robot(spec) -> Robot:
    """A robot by built-in name (``planar2``, ``puma3``) or from a TOML file path."""
    if isinstance(spec, Robot):
        return spec
    spec = str(spec)
    if spec in builtin_names():
        text = resources.files("coopws.data.robots").joinpath(spec + ".toml").read_text()
        return parse_robot(text, spec + ".toml")
    path = Path(spec)
    if not path.is_file():
        raise InputError("robot", spec, f"not a built-in robot ({', '.join(builtin_names())}) and no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError) as exc:
        raise InputError("robot", spec, f"unreadable robot file ({exc.__class__.__name__})") from None
    return parse_robot(text, str(path))


def parse_robot(text: str, filename: str) -> Robot:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(filename, None, f"not valid TOML: {exc}") from None
    _unknown_keys(data, _TOP_KEYS, filename)
    convention = data.get("convention")
    if convention not in CONVENTIONS:
        raise InputError(f"{filename}: convention", convention, "must be 'standard' or 'modified'")
    planar = data.get("planar", False)
    if not isinstance(planar, bool):
        raise InputError(f"{filename}: planar", planar, "must be true or false")
    rows = data.get("joints")
    if not isinstance(rows, list) or not rows:
        raise InputError(f"{filename}: joints", rows, "needs at least one [[joints]] table")
    joints = []
    for k, row in enumerate(rows, start=1):
        where = f"{filename}: joint {k}"
        if not isinstance(row, dict):
            raise InputError(where, row, "must be a table")
        _unknown_keys(row, _JOINT_KEYS, where)
        for key in _JOINT_REQUIRED:
            if key not in row:
                raise InputError(f"{where}, field {key}", None, "is missing")
        values = {key: _number(row[key], f"{where}, field {key}") for key in row}
        if values["min_deg"] > values["max_deg"]:
            raise InputError(f"{where}, field min_deg", values["min_deg"], f"exceeds max_deg = {values['max_deg']}")
        if planar:
            _planar_check(values, where)
        joints.append(Joint(**values))
    tool = None
    if "tool" in data:
        where = f"{filename}: tool"
        row = data["tool"]
        if not isinstance(row, dict):
            raise InputError(where, row, "must be a table")
        _unknown_keys(row, _TOOL_KEYS, where)
        for key in ("alpha_deg", "a", "d"):
            if key not in row:
                raise InputError(f"{where}, field {key}", None, "is missing")
        values = {key: _number(row[key], f"{where}, field {key}") for key in row}
        if planar:
            _planar_check(values, where)
        tool = Tool(**values)
    name = data.get("name", Path(filename).stem)
    if not isinstance(name, str) or not name:
        raise InputError(f"{filename}: name", name, "must be a non-empty string")
    return Robot(name, convention, planar, tuple(joints), tool, str(data.get("source", "")))


def _unknown_keys(table, allowed, where):
    for key in table:
        if key not in allowed:
            raise InputError(f"{where}, field {key}", table[key], f"unknown key; allowed: {', '.join(sorted(allowed))}")


def _number(value, where) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(where, value, "must be a finite number")
    return float(value)


def _planar_check(values, where):
    for key in ("alpha_deg", "d"):
        if values.get(key, 0.0) != 0.0:
            raise InputError(f"{where}, field {key}", values[key], "must be 0 in a planar arm")
