"""Reading a URDF into a Pinocchio model, with errors that name the file and the problem."""

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from ivr_pin.errors import UrdfError


def load_pinocchio_model(urdf: str | os.PathLike[str]) -> pin.Model:
    """Build the fixed-base Pinocchio model of the URDF at ``urdf``.

    The file is parsed as XML first, so a malformed file is reported with its line and column
    rather than as a parser failure deep inside Pinocchio. The model must have at least one
    movable joint and only one-degree-of-freedom joints (revolute or prismatic; no continuous or
    floating joints), so that a configuration is one angle or length per joint (nq == nv).

    Raises:
        UrdfError: the file is missing, not XML, not a ``<robot>``, rejected by Pinocchio, or
            has no usable joints.
    """
    path = Path(urdf)
    if not path.is_file():
        what = "is a directory, not a URDF file" if path.is_dir() else "does not exist"
        raise UrdfError(f"URDF {str(path)!r} {what}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise UrdfError(f"URDF {str(path)!r} is not well-formed XML: {error}") from None
    except OSError as error:
        raise UrdfError(f"URDF {str(path)!r} cannot be read: {error.strerror}") from None
    problem = _structure_problem(root)
    if problem:
        raise UrdfError(f"URDF {str(path)!r}: {problem}")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as error:
        raise UrdfError(
            f"URDF {str(path)!r} was rejected by Pinocchio's URDF parser: {error} "
            "(urdfdom prints the reason on stderr)"
        ) from None
    if model.nq == 0:
        raise UrdfError(f"URDF {str(path)!r} has no movable joints")
    multi = joints_not_one_dof(model)
    if multi:
        raise UrdfError(
            f"URDF {str(path)!r}: only revolute and prismatic joints are supported; "
            f"these joints have other dimensions: {', '.join(multi)}"
        )
    return model


def joints_not_one_dof(model: pin.Model) -> list[str]:
    """The joints of ``model`` with other than one degree of freedom (``nq == nv == 1``), as
    ``"name (nq=…, nv=…)"``: the kinematics here need one angle or length per joint."""
    return [
        f"{name} (nq={joint.nq}, nv={joint.nv})"
        for name, joint in zip(model.names[1:], model.joints[1:], strict=True)
        if joint.nq != 1 or joint.nv != 1
    ]


_JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "fixed", "floating", "planar"})


def _structure_problem(root: ET.Element) -> str:
    """What is wrong with the tree of links and joints, in words, or "" if nothing is."""
    if root.tag != "robot":
        return f"root element is <{root.tag}>; expected <robot>"
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        return "has no <link>"
    if None in links:
        return "a <link> has no name"
    duplicates = sorted({name for name in links if links.count(name) > 1 and name})
    if duplicates:
        return f"links named more than once: {duplicates}"
    children: dict[str, str] = {}
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if not name:
            return "a <joint> has no name"
        if kind not in _JOINT_TYPES:
            return f"joint {name!r} has type {kind!r}; expected one of {sorted(_JOINT_TYPES)}"
        ends: dict[str, str] = {}
        for role in ("parent", "child"):
            element = joint.find(role)
            link = None if element is None else element.get("link")
            if link is None:
                return f"joint {name!r} has no <{role} link=...>"
            if link not in links:
                return f"joint {name!r} names {role} link {link!r}, which is not defined"
            ends[role] = link
        child = ends["child"]
        if child in children:
            return f"link {child!r} is the child of two joints: {children[child]!r} and {name!r}"
        children[child] = name
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        return f"the links must form one tree with one root; roots found: {roots}"
    return ""
