"""Foxglove's well-known messages of a run: ``/tf`` frame transforms and the ``/scene`` geometry.

A plant adapter that can be drawn (the test-bed's ``HoverPlant``) describes itself with a
:class:`Scene3D` returned by its ``scene()`` method: a chain of frames, each turned about its
joint axis by an angle read from the run, and the primitives fixed to each frame. The geometry
is built by the layer that knows the model (``testbed/scene3d.py`` reads the MJCF's geoms);
this module only turns it into ``foxglove.SceneUpdate`` (once) and ``foxglove.FrameTransforms``
(per sample) with the Foxglove SDK's generated types, so it never needs MuJoCo.

Quaternions are ``(x, y, z, w)`` as in Foxglove's ``Quaternion``; lengths are in m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Frame", "Primitive", "Scene3D", "axis_angle", "quat_mul", "scene_update",
           "TransformBuilder", "SHAPES"]

SHAPES = ("cube", "cylinder", "sphere", "triangles")

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Frame:
    """One frame of the chain: ``child`` placed in ``parent``, turned about ``axis``.

    Attributes
    ----------
    child, parent : str
        Frame ids (Foxglove ``child_frame_id``/``parent_frame_id``).
    translation : (3,) floats
        Origin of ``child`` in ``parent``, m.
    rotation : (4,) floats
        Fixed part of the orientation (x, y, z, w), applied before the joint turn.
    axis : (3,) floats or None
        Joint axis in ``child`` (unit); None for a fixed frame.
    source : (str, int) or None
        Where the angle comes from: ``("joints", i)`` is ``telemetry()["joints"][i]`` of the
        plant adapter, ``("r", i)`` the set-point ``r_k[i]`` (the set-point ghost).
    """

    child: str
    parent: str
    translation: Vec3
    rotation: Quat = (0.0, 0.0, 0.0, 1.0)
    axis: Vec3 | None = None
    source: tuple[str, int] | None = None


@dataclass(frozen=True)
class Primitive:
    """A shape fixed to a frame.

    Attributes
    ----------
    frame : str
    name : str
        Geom name (kept in the entity's metadata).
    shape : str
        One of :data:`SHAPES`; a cylinder's axis is its local z; ``triangles``: a mesh given
        by ``points`` (``size`` is then its bounding box, for information).
    position : (3,) floats
    orientation : (4,) floats
        (x, y, z, w) in ``frame``.
    size : (3,) floats
        Full extents along x, y, z, m (a cylinder: diameter, diameter, height).
    color : (4,) floats
        r, g, b, a in [0, 1].
    points : tuple of (3,) floats
        ``triangles`` only: the corners, three per triangle, in the primitive's frame.
    """

    frame: str
    name: str
    shape: str
    position: Vec3
    orientation: Quat
    size: Vec3
    color: tuple[float, float, float, float]
    points: tuple = ()

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"shape: expected one of {', '.join(SHAPES)}, got {self.shape!r}")
        if (self.shape == "triangles") != bool(self.points) or len(self.points) % 3:
            raise ValueError("points: expected three corners per triangle for a 'triangles' "
                             "primitive, and none for the other shapes")


@dataclass(frozen=True)
class Scene3D:
    """What a drawable plant adapter's ``scene()`` returns.

    Attributes
    ----------
    frames : tuple of Frame
        Parents before children; the first parent is the root (the 3-D panel's fixed frame).
    primitives : tuple of Primitive
    """

    frames: tuple[Frame, ...]
    primitives: tuple[Primitive, ...]

    @property
    def root(self) -> str:
        return self.frames[0].parent if self.frames else ""


def axis_angle(axis: Sequence[float], angle: float) -> Quat:
    """Quaternion (x, y, z, w) of a turn by ``angle`` (rad) about the unit ``axis``.

    Examples
    --------
    >>> [round(v, 6) for v in axis_angle((0, 0, 1), math.pi)]
    [0.0, 0.0, 1.0, 0.0]
    """
    s = math.sin(0.5 * angle)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle))


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a b`` of quaternions (x, y, z, w): turn by ``b``, then by ``a``.

    Examples
    --------
    >>> q = axis_angle((1, 0, 0), 0.3)
    >>> [round(v, 12) for v in quat_mul(q, (0, 0, 0, 1))] == [round(v, 12) for v in q]
    True
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def scene_update(scene: Scene3D):
    """The ``foxglove.SceneUpdate`` of ``scene``: one frame-locked entity per frame.

    Parameters
    ----------
    scene : Scene3D

    Returns
    -------
    foxglove.messages.SceneUpdate
        Entities live forever (lifetime 0) and move with their frame.
    """
    from foxglove.messages import (
        Color,
        CubePrimitive,
        CylinderPrimitive,
        KeyValuePair,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        SpherePrimitive,
        Timestamp,
        TriangleListPrimitive,
        Vector3,
    )
    kinds = {"cube": CubePrimitive, "cylinder": CylinderPrimitive, "sphere": SpherePrimitive}
    by_frame: dict[str, dict[str, list]] = {}
    names: dict[str, list] = {}
    for p in scene.primitives:
        x, y, z, w = p.orientation
        pose = Pose(position=Vector3(x=p.position[0], y=p.position[1], z=p.position[2]),
                    orientation=Quaternion(x=x, y=y, z=z, w=w))
        r, g, b, a = p.color
        color = Color(r=r, g=g, b=b, a=a)
        if p.shape == "triangles":
            prim = TriangleListPrimitive(pose=pose, color=color,
                                         points=[Point3(x=x, y=y, z=z) for x, y, z in p.points])
        else:
            extra = {"bottom_scale": 1.0, "top_scale": 1.0} if p.shape == "cylinder" else {}
            prim = kinds[p.shape](pose=pose, color=color, **extra,
                                  size=Vector3(x=p.size[0], y=p.size[1], z=p.size[2]))
        by_frame.setdefault(p.frame, {s: [] for s in SHAPES})[p.shape].append(prim)
        names.setdefault(p.frame, []).append(p.name)
    entities = [SceneEntity(timestamp=Timestamp(0, 0), frame_id=frame, id=frame,
                            frame_locked=True,
                            metadata=[KeyValuePair(key="geoms", value=" ".join(names[frame]))],
                            cubes=shapes["cube"], cylinders=shapes["cylinder"],
                            spheres=shapes["sphere"], triangles=shapes["triangles"])
                for frame, shapes in by_frame.items()]
    return SceneUpdate(entities=entities)


class TransformBuilder:
    """Builds the per-sample ``foxglove.FrameTransforms`` of a :class:`Scene3D`'s chain.

    Parameters
    ----------
    frames : sequence of Frame

    Examples
    --------
    >>> b = TransformBuilder([Frame("roll", "base", (0, 0, 0.4), axis=(-1, 0, 0),
    ...                             source=("joints", 0))])
    >>> msg = b.message(10_000_000, {"joints": [0.1]}, {"r": [[0.0]]}, 0)
    >>> type(msg).__name__
    'FrameTransforms'
    """

    def __init__(self, frames: Sequence[Frame]):
        from foxglove.messages import (
            FrameTransform,
            FrameTransforms,
            Quaternion,
            Timestamp,
            Vector3,
        )
        self._types = FrameTransform, FrameTransforms, Quaternion, Timestamp
        # the fixed rotation is skipped when it is the identity (every frame of the Hover)
        self._frames = [(f, Vector3(x=f.translation[0], y=f.translation[1], z=f.translation[2]),
                         tuple(f.rotation) != (0.0, 0.0, 0.0, 1.0)) for f in frames]

    def message(self, ns: int, telemetry: dict | None, log: dict, k: int):
        """The transforms at sample ``k`` (time ``ns``); angles from ``telemetry`` and ``log``.

        A non-finite angle (a diverging run) is drawn as 0 rather than written as NaN.
        """
        FrameTransform, FrameTransforms, Quaternion, Timestamp = self._types
        stamp = Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        out = []
        for f, translation, turned in self._frames:
            q = f.rotation
            if f.axis is not None:
                key, i = f.source
                angle = float((telemetry or {}).get(key, [0.0] * (i + 1))[i]) \
                    if key == "joints" else float(log[key][k][i])
                q = axis_angle(f.axis, angle if math.isfinite(angle) else 0.0)
                if turned:
                    q = quat_mul(f.rotation, q)
            out.append(FrameTransform(timestamp=stamp, parent_frame_id=f.parent,
                                      child_frame_id=f.child, translation=translation,
                                      rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
        return FrameTransforms(transforms=out)
