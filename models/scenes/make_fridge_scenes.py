"""Writes the SDF files of the refrigerator behaviour's static scene (report §4.3, Fig. 25).

Run ``python models/scenes/make_fridge_scenes.py`` to regenerate ``dot_sheet.sdf`` (with
``dot_sheet_dots.obj``) and ``fridge.sdf`` beside it. Visual-only elements (dots) carry no
collision geometry. The
objects on the shelf (cans, bottles, boxes with printed labels) are generated from the
scenario's object kinds by ``kiel_drake.behaviors.fridge.objects``.
"""

from pathlib import Path

HERE = Path(__file__).resolve().parent
DRAKE = 'xmlns:drake="http://drake.mit.edu"'
HYDRO = """<drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:mesh_resolution_hint>0.02</drake:mesh_resolution_hint>
          <drake:hydroelastic_modulus>1.0e7</drake:hydroelastic_modulus>
          <drake:mu_dynamic>0.8</drake:mu_dynamic>
          <drake:mu_static>0.8</drake:mu_static>
          <drake:hunt_crossley_dissipation>3.0</drake:hunt_crossley_dissipation>
        </drake:proximity_properties>"""

#: Dot sheet: pitch, dot size, extent (half-width), marker size.
PITCH, DOT, EXTENT, MARKER = 0.04, 0.020, 0.70, 0.034


def _visual(name, pose, geometry, rgba):
    return (f'      <visual name="{name}"><pose>{pose}</pose><geometry>{geometry}</geometry>'
            f'<material><diffuse>{rgba}</diffuse></material></visual>\n')


def _dot_boxes():
    """(centre x, y, side) of every dot (the marker at the origin larger)."""
    n = int(round(EXTENT / PITCH))
    return [(round(i * PITCH, 4), round(j * PITCH, 4), MARKER if i == 0 and j == 0 else DOT)
            for i in range(-n, n + 1) for j in range(-n, n + 1)]


def dot_sheet_dots() -> str:
    """Every dot, a box 1 mm high on the sheet, in one OBJ mesh: one geometry instead of 1369.

    The render engine clones every geometry into each Context: with a box visual per dot the
    calibration renderer took 1.5 s to build and 86-110 ms an 832² image, with one mesh
    0.33-0.37 s and 56-59 ms. The images are the boxes' (12 of the calibration run's 13 equal
    to the bit, in one 7 pixels at dot edges differ), and the reconstruction learned from
    them is the same to 0.004 % of depth (mean error 1.763 -> 1.767 %, p95 4.351 -> 4.317 %)."""
    normals = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
    # the corners of a face, counter-clockwise seen from outside, as (x, y, z) in {0, 1}
    faces = (((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)),
             ((0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0)),
             ((0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0)),
             ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)),
             ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)),
             ((0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)))
    out = [f"# {len(_dot_boxes())} calibration dots (make_fridge_scenes.py)\n"]
    out += [f"vn {x} {y} {z}\n" for x, y, z in normals]
    lines = []
    for k, (cx, cy, side) in enumerate(_dot_boxes()):
        h = side / 2
        for a in (0, 1):
            for b in (0, 1):
                for c in (0, 1):
                    out.append(f"v {cx + (h if a else -h):.5f} {cy + (h if b else -h):.5f} "
                               f"{0.001 if c else 0.0:.5f}\n")
        for m, face in enumerate(faces):
            v = [8 * k + 4 * a + 2 * b + c + 1 for a, b, c in face]
            lines.append(f"f {v[0]}//{m + 1} {v[1]}//{m + 1} {v[2]}//{m + 1}\n"
                         f"f {v[0]}//{m + 1} {v[2]}//{m + 1} {v[3]}//{m + 1}\n")
    return "".join(out + lines)


def dot_sheet() -> str:
    s = 2 * EXTENT + PITCH
    return (f'<?xml version="1.0"?>\n<!-- Calibration sheet (report 4.3 item 1): white {s:.2f} m '
            f'square, dark {DOT * 1000:.0f} mm dots every {PITCH * 1000:.0f} mm, a '
            f'{MARKER * 1000:.0f} mm marker dot at the origin (dot_sheet_dots.obj). Visual only. '
            'Top face at z=0. -->\n'
            '<sdf version="1.9">\n  <model name="dot_sheet">\n    <link name="sheet">\n'
            + _visual("paper", "0 0 -0.002 0 0 0", f"<box><size>{s} {s} 0.004</size></box>",
                      "0.95 0.95 0.93 1")
            + _visual("dots", "0 0 0 0 0 0", "<mesh><uri>dot_sheet_dots.obj</uri></mesh>",
                      "0.08 0.08 0.08 1")
            + "    </link>\n  </model>\n</sdf>\n")


def fridge() -> str:
    """Open cabinet, front opening at x=0 of its frame, bottom shelf top at z=0."""
    parts = {  # name: (centre, size)
        "bottom": ((0.22, 0.0, -0.02), (0.44, 0.70, 0.04)),
        "top": ((0.22, 0.0, 0.44), (0.44, 0.70, 0.04)),
        "left": ((0.22, 0.37, 0.21), (0.44, 0.04, 0.50)),
        "right": ((0.22, -0.37, 0.21), (0.44, 0.04, 0.50)),
        "back": ((0.46, 0.0, 0.21), (0.04, 0.78, 0.50)),
    }
    out = ['<?xml version="1.0"?>\n<!-- Refrigerator cabinet (report Fig. 25): open front at '
           'x=0, shelf top at z=0, inner height 0.42 m, inner width 0.70 m, depth 0.44 m. -->\n'
           f'<sdf version="1.9">\n  <model name="fridge" {DRAKE}>\n    <link name="cabinet">\n']
    for name, (c, s) in parts.items():
        pose = f"{c[0]} {c[1]} {c[2]} 0 0 0"
        geo = f"<box><size>{s[0]} {s[1]} {s[2]}</size></box>"
        rgba = "0.88 0.90 0.92 1" if name != "back" else "0.80 0.82 0.85 1"
        out.append(_visual(name, pose, geo, rgba))
        out.append(f'      <collision name="{name}"><pose>{pose}</pose><geometry>{geo}'
                   f'</geometry>\n        {HYDRO}\n      </collision>\n')
    out.append("    </link>\n  </model>\n</sdf>\n")
    return "".join(out)


if __name__ == "__main__":
    (HERE / "dot_sheet_dots.obj").write_text(dot_sheet_dots())
    (HERE / "dot_sheet.sdf").write_text(dot_sheet())
    (HERE / "fridge.sdf").write_text(fridge())
