"""Writes one of our model files (TOML) as a plain parameter list for bench.cpp.

    python export_model.py MODEL.toml [FIXTURE.json] > MODEL.txt

Reads the TOML exactly as tests/oracle/pinocchio_dynamics.py does (defaults: parent = previous
link, origin xyz = rpy = 0, off-diagonal inertia 0; the axis is normalised in C++). Lines:

    gravity gx gy gz
    link NAME PARENT TYPE ax ay az x y z roll pitch yaw mass cx cy cz ixx ixy ixz iyy iyz izz
    point NAME LINK px py pz
    check KEY v1 v2 ...

PARENT and LINK are 0-based link indices (-1 = base); TYPE is revolute or prismatic. With a
Pinocchio fixture from tests/fixtures (written by the oracle), the `check` lines carry its first
state and Pinocchio's results for it, so that bench.cpp can verify it built the same model.
"""

from __future__ import annotations

import json
import pathlib
import sys

import tomllib


def fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def main() -> None:
    path = pathlib.Path(sys.argv[1])
    spec = tomllib.loads(path.read_text())
    out = [f"gravity {fmt(spec.get('gravity', [0.0, 0.0, -9.81]))}"]
    index = {"base": -1}
    previous = "base"
    for i, link in enumerate(spec["links"]):
        parent = index[link.get("parent", previous)]
        j = link["joint"]
        origin = j.get("origin", {})
        ine = link["inertial"]
        t = ine["inertia"]
        off = [t.get(k, 0.0) for k in ("ixy", "ixz", "iyz")]
        inertia = [t["ixx"], off[0], off[1], t["iyy"], off[2], t["izz"]]
        out.append(
            " ".join(
                [
                    "link",
                    link["name"],
                    str(parent),
                    j["type"],
                    fmt(j["axis"]),
                    fmt(origin.get("xyz", [0.0, 0.0, 0.0])),
                    fmt(origin.get("rpy", [0.0, 0.0, 0.0])),
                    fmt([ine["mass"]]),
                    fmt(ine["com"]),
                    fmt(inertia),
                ]
            )
        )
        index[link["name"]] = i
        previous = link["name"]
    for p in spec.get("points", []):
        out.append(f"point {p['name']} {index[p['link']]} {fmt(p['position'])}")
    if len(sys.argv) > 2 and pathlib.Path(sys.argv[2]).exists():
        state = json.loads(pathlib.Path(sys.argv[2]).read_text())["states"][0]
        for key in ("q", "qd", "qdd", "rnea", "bias", "gravity"):
            out.append(f"check {key} {fmt(state[key])}")
        out.append(f"check mass_matrix {fmt(v for row in state['mass_matrix'] for v in row)}")
        if "hand" in state["points"]:
            hand = state["points"]["hand"]
            out.append(f"check hand_jacobian {fmt(v for row in hand['jacobian'] for v in row)}")
            out.append(f"check hand_drift {fmt(hand['drift'])}")
    print("\n".join(out))


if __name__ == "__main__":
    main()
