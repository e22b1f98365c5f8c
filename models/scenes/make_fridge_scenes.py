"""Writes the SDF files of the refrigerator behaviour (report §4.3, Fig. 25).

Run ``python models/scenes/make_fridge_scenes.py`` to regenerate ``dot_sheet.sdf``,
``fridge.sdf``, ``drink_can.sdf``, ``goal_can.sdf`` and ``beer_bottle.sdf`` beside it.
Visual-only elements (dots, label patches) carry no collision geometry.
"""

from pathlib import Path

import numpy as np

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


def dot_sheet() -> str:
    s = 2 * EXTENT + PITCH
    out = [f'<?xml version="1.0"?>\n<!-- Calibration sheet (report 4.3 item 1): white {s:.2f} m '
           f'square, dark {DOT * 1000:.0f} mm dots every {PITCH * 1000:.0f} mm, a '
           f'{MARKER * 1000:.0f} mm marker dot at the origin. Visual only. Top face at z=0. -->\n'
           '<sdf version="1.9">\n  <model name="dot_sheet">\n    <link name="sheet">\n']
    out.append(_visual("paper", "0 0 -0.002 0 0 0", f"<box><size>{s} {s} 0.004</size></box>",
                       "0.95 0.95 0.93 1"))
    n = int(round(EXTENT / PITCH))
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            size = MARKER if i == 0 and j == 0 else DOT
            out.append(_visual(f"dot_{i}_{j}", f"{i * PITCH:.4f} {j * PITCH:.4f} 0.0005 0 0 0",
                               f"<box><size>{size} {size} 0.001</size></box>",
                               "0.08 0.08 0.08 1"))
    out.append("    </link>\n  </model>\n</sdf>\n")
    return "".join(out)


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


def _labels(radius, z0, z1, n_rows, rgba_dark, rgba_bright):
    """Printed label: a checker band of dark and bright patches around the cylinder."""
    out = []
    n_around = 12
    h = (z1 - z0) / n_rows
    w = 2 * np.pi * radius / n_around
    for r in range(n_rows):
        for k in range(n_around):
            a = 2 * np.pi * (k + 0.5) / n_around
            rgba = rgba_dark if (r + k) % 2 == 0 else rgba_bright
            x, y = (radius + 0.001) * np.cos(a), (radius + 0.001) * np.sin(a)
            z = z0 + (r + 0.5) * h
            out.append(_visual(f"label_{r}_{k}", f"{x:.5f} {y:.5f} {z:.4f} 0 0 {a:.5f}",
                               f"<box><size>0.002 {0.98 * w:.4f} {0.98 * h:.4f}</size></box>",
                               rgba))
    return out


def can(name: str, colour: str, static: bool) -> str:
    radius, height = 0.03, 0.12
    out = [f'<?xml version="1.0"?>\n<!-- Drink can ({radius * 2000:.0f} mm x {height * 1000:.0f}'
           ' mm) with a printed label (dark/bright patches: grey-level corners for SUSAN). '
           'Frame at the bottom centre. -->\n'
           f'<sdf version="1.9">\n  <model name="{name}" {DRAKE}>\n    <link name="body">\n'
           f'      <inertial><pose>0 0 {height / 2} 0 0 0</pose><mass>0.15</mass><inertia>'
           '<ixx>2.2e-4</ixx><iyy>2.2e-4</iyy><izz>0.7e-4</izz><ixy>0</ixy><ixz>0</ixz>'
           '<iyz>0</iyz></inertia></inertial>\n']
    geo = f"<cylinder><radius>{radius}</radius><length>{height}</length></cylinder>"
    out.append(_visual("tin", f"0 0 {height / 2} 0 0 0", geo, colour))
    out += _labels(radius, 0.025, 0.095, 3, "0.05 0.05 0.05 1", "0.97 0.97 0.95 1")
    out.append(f'      <collision name="tin"><pose>0 0 {height / 2} 0 0 0</pose><geometry>{geo}'
               f'</geometry>\n        {HYDRO}\n      </collision>\n')
    out.append("    </link>\n  </model>\n</sdf>\n")
    del static
    return "".join(out)


def bottle() -> str:
    radius, height, neck_r, neck_h = 0.033, 0.17, 0.013, 0.08
    out = ['<?xml version="1.0"?>\n<!-- Beer bottle: body cylinder and neck, printed label. '
           'Frame at the bottom centre. -->\n'
           f'<sdf version="1.9">\n  <model name="beer_bottle" {DRAKE}>\n    <link name="body">\n'
           '      <inertial><pose>0 0 0.1 0 0 0</pose><mass>0.5</mass><inertia><ixx>1.5e-3</ixx>'
           '<iyy>1.5e-3</iyy><izz>2.7e-4</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>'
           '</inertial>\n']
    body = f"<cylinder><radius>{radius}</radius><length>{height}</length></cylinder>"
    neck = f"<cylinder><radius>{neck_r}</radius><length>{neck_h}</length></cylinder>"
    out.append(_visual("glass", f"0 0 {height / 2} 0 0 0", body, "0.30 0.62 0.30 1"))
    out.append(_visual("neck", f"0 0 {height + neck_h / 2} 0 0 0", neck, "0.30 0.62 0.30 1"))
    out += _labels(radius, 0.04, 0.13, 3, "0.05 0.05 0.05 1", "0.95 0.92 0.75 1")
    for nm, pose, geo in (("glass", f"0 0 {height / 2} 0 0 0", body),
                          ("neck", f"0 0 {height + neck_h / 2} 0 0 0", neck)):
        out.append(f'      <collision name="{nm}"><pose>{pose}</pose><geometry>{geo}'
                   f'</geometry>\n        {HYDRO}\n      </collision>\n')
    out.append("    </link>\n  </model>\n</sdf>\n")
    return "".join(out)


if __name__ == "__main__":
    (HERE / "dot_sheet.sdf").write_text(dot_sheet())
    (HERE / "fridge.sdf").write_text(fridge())
    (HERE / "drink_can.sdf").write_text(can("drink_can", "0.92 0.78 0.20 1", True))
    (HERE / "goal_can.sdf").write_text(can("goal_can", "0.35 0.55 0.90 1", False))
    (HERE / "beer_bottle.sdf").write_text(bottle())
