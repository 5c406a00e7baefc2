"""The URDFs of pybullet_data that PyBullet itself loads with movable joints, and what hqpbench
makes of each: the table in docs/robots.md (rewrite it: python tests/urdf_corpus.py)."""

from __future__ import annotations

from pathlib import Path

import pybullet
import pybullet_data

from hqpbench._c_output import c_output_silenced
from hqpbench.exceptions import HQPBenchError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "robots.md"
START, END = "<!-- urdf-corpus:start -->", "<!-- urdf-corpus:end -->"
# degrees of freedom of PyBullet's joint types (its own loader, not hqpbench's)
_DOF = {pybullet.JOINT_REVOLUTE: 1, pybullet.JOINT_PRISMATIC: 1, pybullet.JOINT_SPHERICAL: 3,
        pybullet.JOINT_PLANAR: 3}
_KIND = {pybullet.JOINT_REVOLUTE: "revolute", pybullet.JOINT_PRISMATIC: "prismatic",
         pybullet.JOINT_SPHERICAL: "spherical", pybullet.JOINT_PLANAR: "planar"}


def pybullet_movable() -> list[tuple[str, int, str]]:
    """(path relative to pybullet_data, degrees of freedom, joint kinds) of every URDF that
    PyBullet loads with at least one movable joint."""
    root = Path(pybullet_data.getDataPath())
    out = []
    with c_output_silenced((1, 2)):
        cid = pybullet.connect(pybullet.DIRECT)
        try:
            for path in sorted(root.rglob("*.urdf")):
                try:
                    body = pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
                except pybullet.error:
                    continue
                types = [pybullet.getJointInfo(body, j, physicsClientId=cid)[2]
                         for j in range(pybullet.getNumJoints(body, physicsClientId=cid))]
                pybullet.removeBody(body, physicsClientId=cid)
                dof = sum(_DOF.get(t, 0) for t in types)
                if dof:
                    kinds = sorted({_KIND[t] for t in types if t in _KIND})
                    out.append((path.relative_to(root).as_posix(), dof, ", ".join(kinds)))
        finally:
            pybullet.disconnect(cid)
    return out


def outcomes() -> list[tuple[str, int, str, str]]:
    """(file, PyBullet's degrees of freedom, joint kinds, hqpbench's outcome)."""
    from hqpbench.robot import RobotModel

    root = Path(pybullet_data.getDataPath())
    rows = []
    for rel, dof, kinds in pybullet_movable():
        try:
            model = RobotModel.from_file(root / rel)
        except HQPBenchError as exc:
            outcome = f"refused: {exc}".replace(str(root) + "/", "")
        else:
            outcome = f"loads, nq = {model.nq}"
            model.close()
        rows.append((rel, dof, kinds, outcome))
    return rows


def table(rows) -> str:
    lines = ["| file | degrees of freedom (PyBullet) | joint types | hqpbench |", "|---|---|---|---|"]
    lines += [f"| `{rel}` | {dof} | {kinds} | {outcome} |" for rel, dof, kinds, outcome in rows]
    return "\n".join(lines)


def documented() -> str:
    text = DOCS.read_text()
    return text[text.index(START) + len(START):text.index(END)].strip()


if __name__ == "__main__":  # rewrite the table in docs/robots.md
    text = DOCS.read_text()
    head, tail = text[:text.index(START) + len(START)], text[text.index(END):]
    DOCS.write_text(f"{head}\n{table(outcomes())}\n{tail}")
