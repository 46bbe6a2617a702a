"""Rewrite an MJCF file so that every body has at most one joint (robots/CONVENTIONS.md).

Pinocchio 3.8 turns several joints of one body into a composite joint whose Coriolis matrix and
RNEA derivatives are wrong (pinocchio#2053), which would make dM/dt wrong. Each extra joint gets a
carrier body of negligible inertia (MuJoCo needs a positive mass) nested at the same place.

    python scripts/split_joints.py robots/NAME.xml   # rewrites in place, comments kept
"""

import sys
import xml.etree.ElementTree as ET

CARRIER = {"pos": "0 0 0", "mass": "1e-6", "diaginertia": "1e-9 1e-9 1e-9"}


def split(body: ET.Element) -> None:
    for child in list(body):
        if child.tag == "body":
            split(child)
    joints = [c for c in body if c.tag == "joint"]
    if len(joints) < 2:
        return
    # body(j1..jk, rest) -> body(j1, carrier) > carrier(j2, carrier) > ... > inner(jk, rest)
    rest = [c for c in body if c.tag != "joint"]
    name = body.get("name", "body")
    for c in list(body):
        body.remove(c)
    outer = body
    for i, j in enumerate(joints[:-1]):
        outer.append(j)
        ET.SubElement(outer, "inertial", CARRIER)
        inner = ET.SubElement(outer, "body", {"name": f"{name}_carrier{i + 1}"})
        outer = inner
    outer.append(joints[-1])
    for c in rest:
        outer.append(c)
    # the named body keeps its name on the innermost level (frames, sites and geoms stay there)
    outer.set("name", name)
    body.set("name", f"{name}_carrier0")


def main(path: str) -> None:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    tree = ET.parse(path, parser)
    for wb in tree.getroot().iter("worldbody"):
        for b in list(wb):
            if b.tag == "body":
                split(b)
    ET.indent(tree, space="  ")
    tree.write(path, encoding="unicode", xml_declaration=False)


if __name__ == "__main__":
    for p in sys.argv[1:]:
        main(p)
