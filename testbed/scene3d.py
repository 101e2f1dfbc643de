"""The Hover as Foxglove draws it: frames and primitives read from the compiled MJCF.

:func:`hover_scene` turns the model's kinematic chain (base -> yaw -> pitch -> roll, with the
joint axes of ``models/hover3dof.xml``) and its drawn geoms (frame, arms, motors, propellers,
and the shields, meshes sent as triangle lists; in their materials' colours) into an
:class:`etpc.io.scene3d.Scene3D`; the set-point ghost of ``models/scene.xml`` becomes the frame
``setpoint``, turned to r_k about the roll axis. ``HoverPlant.scene()`` returns it, and
:class:`etpc.io.recording.McapRecorder` writes it as ``/scene`` and ``/tf``. The floor is left
out: Foxglove draws its own grid.
"""

from __future__ import annotations

from etpc.io.scene3d import Frame, Primitive, Scene3D

__all__ = ["hover_scene", "FRAME_IDS"]

# MJCF body -> Foxglove frame id; joint name -> index in HoverPlant.telemetry()["joints"]
FRAME_IDS = {"base": "base", "yaw_link": "yaw", "pitch_link": "pitch", "frame": "roll",
             "setpoint": "setpoint"}
_JOINT_INDEX = {"yaw": 0, "pitch": 1, "roll": 2}


def _xyzw(wxyz):
    w, x, y, z = (float(v) for v in wxyz)
    return (x, y, z, w)


def _mesh_points(model, g):
    """The corners of geom ``g``'s mesh triangles, three per face, in the geom's frame."""
    mesh = int(model.geom_dataid[g])
    v0, f0 = int(model.mesh_vertadr[mesh]), int(model.mesh_faceadr[mesh])
    verts = model.mesh_vert[v0:v0 + int(model.mesh_vertnum[mesh])]
    faces = model.mesh_face[f0:f0 + int(model.mesh_facenum[mesh])]
    return tuple(tuple(float(c) for c in verts[i]) for face in faces for i in face)


def _shape(mj, gtype, size):
    """(shape, full extents) of a geom, or None for a type Foxglove has no primitive for."""
    s = [float(v) for v in size]
    if gtype == mj.mjtGeom.mjGEOM_MESH:
        return "triangles", (0.0, 0.0, 0.0)
    if gtype == mj.mjtGeom.mjGEOM_BOX:
        return "cube", (2 * s[0], 2 * s[1], 2 * s[2])
    if gtype == mj.mjtGeom.mjGEOM_CYLINDER:
        return "cylinder", (2 * s[0], 2 * s[0], 2 * s[1])
    if gtype == mj.mjtGeom.mjGEOM_CAPSULE:     # drawn as a cylinder of the capsule's length
        return "cylinder", (2 * s[0], 2 * s[0], 2 * (s[1] + s[0]))
    if gtype == mj.mjtGeom.mjGEOM_SPHERE:
        return "sphere", (2 * s[0],) * 3
    if gtype == mj.mjtGeom.mjGEOM_ELLIPSOID:
        return "sphere", (2 * s[0], 2 * s[1], 2 * s[2])
    return None


def hover_scene(model) -> Scene3D:
    """The :class:`~etpc.io.scene3d.Scene3D` of a compiled Hover scene.

    Parameters
    ----------
    model : mujoco.MjModel
        A model compiled by :func:`testbed.model.compile_model` (pitch/yaw may be locked: a
        locked joint's frame is fixed).

    Returns
    -------
    Scene3D

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.testbed.model import compile_model
    >>> scn = load_scenario("experiment1")
    >>> scene = hover_scene(compile_model(scn["testbed"], scn["plant"]["Ts"]))
    >>> [(f.parent, f.child) for f in scene.frames]
    [('base', 'yaw'), ('yaw', 'pitch'), ('pitch', 'roll'), ('pitch', 'setpoint')]
    """
    import mujoco as mj
    frames = []
    for body, frame in FRAME_IDS.items():
        if body in ("base", "setpoint"):
            continue
        b = model.body(body)
        parent = FRAME_IDS[model.body(int(model.body_parentid[b.id])).name]
        axis = source = None
        if model.body_jntnum[b.id]:
            j = int(model.body_jntadr[b.id])
            axis = tuple(float(v) for v in model.jnt_axis[j])
            source = ("joints", _JOINT_INDEX[model.joint(j).name])
        frames.append(Frame(frame, parent, tuple(float(v) for v in model.body_pos[b.id]),
                            _xyzw(model.body_quat[b.id]), axis, source))
    roll = next(f for f in frames if f.child == "roll")
    # the ghost sits where the roll frame is, turned to the set-point about the roll axis
    frames.append(Frame("setpoint", roll.parent, roll.translation, roll.rotation,
                        roll.axis or (-1.0, 0.0, 0.0), ("r", 0)))
    prims = []
    bodies = {model.body(name).id: frame for name, frame in FRAME_IDS.items()}
    for g in range(model.ngeom):
        frame = bodies.get(int(model.geom_bodyid[g]))
        shape = _shape(mj, model.geom_type[g], model.geom_size[g])
        if frame is None or shape is None:
            continue
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        points = _mesh_points(model, g) if shape[0] == "triangles" else ()
        prims.append(Primitive(frame, model.geom(g).name or f"geom{g}", shape[0],
                               tuple(float(v) for v in model.geom_pos[g]),
                               _xyzw(model.geom_quat[g]), shape[1],
                               tuple(float(v) for v in rgba), points))
    return Scene3D(tuple(frames), tuple(prims))

