"""Hull radiation and hydrostatic coefficients from the hull's geometry, with Capytaine.

model.md section 5: the added-mass and radiation-damping matrices, the
hydrostatic stiffness and the wetted areas depend only on the hull's shape
(and the frequency), so they are computed offline, once per hull, by the
boundary-element solver Capytaine (linear potential flow, zero forward speed,
infinite depth), and written to a data file beside the boat file
(``rowsim hull``). This module is the solver only: the data file's format,
its reading, writing and check against a boat file (one whose hull parameters
no longer match is refused, never silently used) are
components/hull_coefficients.py, which simulations use without Capytaine.

Conventions: boat frame axes (X to the bow, Y to port, Z up), moments about
the hull's centre of gravity G, dofs in the order surge, sway, heave, roll,
pitch, yaw (rotations about the boat axes through G); the solver's frame has
the free surface at z = 0 and G at z = -centre_z above it (the design
waterline passes through the section centres, orchestrator/boat.py). The
force of the radiated waves is -A(omega) alpha'' - B(omega) alpha', alpha the
secondary motions. docs/hull-hydrodynamics.md describes the method and the
mesh convergence.
"""
from __future__ import annotations

import os
import time

import numpy as np

from rowsim.components import hull_coefficients, hull_mesh
# the data file's name and writer, for `rowsim hull` (orchestrator/cli.py)
from rowsim.components.hull_coefficients import default_path, write  # noqa: F401

CAPYTAINE_DOFS = ["Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw"]
# cadences (strokes/min) tabulated: the studies' 25-45 /min with a margin, every 1 /min
# (linear interpolation half-way between them: added mass within 0.15 %, damping within 2 %
# of a direct solve, docs/hull-hydrodynamics.md)
CADENCES = tuple(float(c) for c in range(20, 49))
# the most panels a mesh may have: the solver's dense influence matrices are
# panels^2 complex numbers each (20,000 panels: 6.4 GB a matrix)
MAX_PANELS = 20_000
HEAVES = (-0.02, -0.01, 0.0, 0.01, 0.02)          # m, G up
PITCHES = (-1.0, -0.5, 0.0, 0.5, 1.0)             # deg, bow down


def geometry(sc):
    """Parametric-shape parameters of the mesh: (L, a0, p, x_m, freeboard, z_c).

    Circular sections (hull.fullness): a0 of the exact shape displacing the
    design volume. Elliptic sections (hull.beam, hull.draft): the strips'
    a0 and fullness (components/build.py hull_shape); ``draft_ratio(sc)``
    gives their k."""
    h, w = sc["hull"], sc["water"]
    if "beam" in h:
        from rowsim.components.build import hull_shape
        shape = hull_shape(sc)
        return h["length"], shape.section_radius, shape.fullness, h["midship_x"], h["freeboard"], h["centre_z"]
    a0 = hull_mesh.design_section_radius(h["length"], h["fullness"],
                                         h["design_displacement"] / w["density"])
    return h["length"], a0, h["fullness"], h["midship_x"], h["freeboard"], h["centre_z"]


def draft_ratio(sc):
    """k = draft / half-beam of the sections (1 for circles)."""
    h = sc["hull"]
    return 2.0 * h["draft"] / h["beam"] if "beam" in h else 1.0


def solve_radiation(mesh, rotation_center, omegas, rho, g, symmetric=False):
    """Added mass and damping (n_omega, 6, 6), [influenced, radiating], from Capytaine."""
    import capytaine as cpt
    body = cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(rotation_center=rotation_center))
    solver = cpt.BEMSolver()
    A = np.zeros((len(omegas), 6, 6))
    B = np.zeros((len(omegas), 6, 6))
    for n, w in enumerate(omegas):
        for j, dof in enumerate(CAPYTAINE_DOFS):
            r = solver.solve(cpt.RadiationProblem(body=body, radiating_dof=dof, omega=float(w),
                                                  rho=rho, g=g), keep_details=False)
            for i, inf in enumerate(CAPYTAINE_DOFS):
                A[n, i, j] = r.added_mass[inf]
                B[n, i, j] = r.radiation_damping[inf]
    return A, B


def symmetric_immersed_mesh(full, centre_z, midship_x):
    """The immersed mesh as Capytaine reflection-symmetric mesh (port/starboard, and
    fore/aft when the mid-length is at G), which the solver exploits."""
    import capytaine as cpt
    im = hull_mesh.immersed_mesh(full, centre_z)
    half = im.clipped(origin=(0.0, 0.0, 0.0), normal=(0.0, -1.0, 0.0))
    if midship_x == 0.0:
        quarter = half.clipped(origin=(0.0, 0.0, 0.0), normal=(-1.0, 0.0, 0.0))
        half = cpt.ReflectionSymmetricMesh(half=quarter, plane="yOz")
    return cpt.ReflectionSymmetricMesh(half=half, plane="xOz")


def hydrostatics(mesh_immersed, G, rho, g):
    """Capytaine's 6 x 6 hydrostatic stiffness of the buoyancy about G (boat axes).

    With the rotation centre at the centre of mass, Capytaine's gravity terms
    m g (z_G - z_c) vanish, leaving the buoyancy's own restoring matrix about G,
    which is what the hydrodynamics unit's hydrostatics linearise to.
    """
    import capytaine as cpt
    # two-point Gauss-Legendre panel quadrature: the waterplane moments of
    # inertia are then exact on flat panels (one point per panel is not)
    mesh_immersed = mesh_immersed.with_quadrature("Gauss-Legendre 2")
    body = cpt.FloatingBody(mesh=mesh_immersed, dofs=cpt.rigid_body_dofs(rotation_center=G),
                            center_of_mass=G, mass=rho * mesh_immersed.volume)
    K = body.compute_hydrostatic_stiffness(rho=rho, g=g)
    return K.sel(influenced_dof=CAPYTAINE_DOFS, radiating_dof=CAPYTAINE_DOFS).values.astype(float)


def compute(sc, panels_length=hull_mesh.PANELS_LENGTH, panels_girth=hull_mesh.PANELS_GIRTH,
            panels_side=hull_mesh.PANELS_SIDE, cadences=CADENCES, boat_file=None, report=None):
    """Everything the data file holds, as a JSON-ready dict."""
    import capytaine as cpt
    cpt.set_logging("WARNING")
    t0 = time.perf_counter()
    rho, g = sc["water"]["density"], sc["water"]["gravity"]
    L, a0, p, xm, fb, zc = geometry(sc)
    full = hull_mesh.hull_mesh(L, a0, p, xm, fb, zc, panels_length, panels_girth, panels_side,
                               draft_ratio=draft_ratio(sc))
    im = hull_mesh.immersed_mesh(full, zc)
    G = (0.0, 0.0, -zc)
    stroke_cadence = float(sc["technique"]["cadence"])
    cadences = sorted(set(float(c) for c in cadences) | {stroke_cadence})
    omegas = [2.0 * np.pi * c / 60.0 for c in cadences]
    A, B = [], []
    mesh_bem = symmetric_immersed_mesh(full, zc, xm)
    for n, w in enumerate(omegas):
        a, b = solve_radiation(mesh_bem, G, [w], rho, g)
        A.append(a[0])
        B.append(b[0])
        if report:
            report(f"cadence {cadences[n]:.0f}/min, omega {w:.4f} rad/s: A33 {a[0][2, 2]:.2f} kg, "
                   f"B33 {b[0][2, 2]:.2f} kg/s")
    A, B = np.array(A), np.array(B)
    asym = max(float(np.abs(M - np.swapaxes(M, -1, -2)).max() / np.abs(M).max()) for M in (A, B))
    K = hydrostatics(im, G, rho, g)
    areas = hull_mesh.wetted_areas(im)
    variation = {"heave": [], "pitch": []}
    for dz in HEAVES:
        variation["heave"].append({"heave": dz, **hull_mesh.wetted_areas(
            hull_mesh.immersed_mesh(full, zc, heave=dz))})
    for th in PITCHES:
        variation["pitch"].append({"pitch_deg": th, **hull_mesh.wetted_areas(
            hull_mesh.immersed_mesh(full, zc, pitch=np.radians(th)))})
    derivs = {}
    for name, rows, key, scale in (("heave", variation["heave"], "heave", 1.0),
                                   ("pitch", variation["pitch"], "pitch_deg", 180.0 / np.pi)):
        lo, hi = rows[1], rows[3]
        step = (hi[key] - lo[key]) / scale
        for q in ("wetted_area", "frontal_area", "waterplane_area", "volume"):
            derivs[f"d_{q}_d_{name}"] = (hi[q] - lo[q]) / step
    stroke_index = cadences.index(stroke_cadence)
    return {
        "format": hull_coefficients.FORMAT,
        "description": "Radiation added mass and damping, hydrostatic stiffness and wetted areas "
                       "of the parametric hull, computed by `rowsim hull`",
        "boat_file": os.path.basename(boat_file) if boat_file else None,
        **hull_coefficients.stamp(sc),
        "shape": {"length": L, "section_radius": a0, "fullness": p, "midship_x": xm,
                  "freeboard": fb, "centre_z": zc, "draft_ratio": draft_ratio(sc),
                  "law": "a(x) = a0 (1 - (2 (x - x_m) / L)^2)^p, half-ellipses of half-beam a and "
                         "depth draft_ratio a (semicircles for 1) centred on the waterline"},
        "solver": {"name": "capytaine", "version": cpt.__version__,
                   "green_function": "Delhommeau (infinite depth)", "method": "indirect",
                   "forward_speed": 0.0, "symmetries": "xOz" + (" and yOz" if xm == 0.0 else "")},
        "mesh": {"panels_length": panels_length, "panels_girth": panels_girth,
                 "panels_side": panels_side, "immersed_panels": int(im.nb_faces),
                 "full_panels": int(full.nb_faces)},
        "reference_point": {"frame": "boat axes, origin at the hull's centre of gravity G",
                            "G_above_waterline": -zc},
        "dofs": hull_coefficients.DOFS,
        "units": {"added_mass": "kg, kg m, kg m^2", "radiation_damping": "kg/s, kg m/s, kg m^2/s",
                  "hydrostatic_stiffness": "N/m, N, N m/rad", "areas": "m^2", "volume": "m^3"},
        "cadences": cadences,
        "frequencies": omegas,
        "stroke_cadence": stroke_cadence,
        "stroke_index": stroke_index,
        "added_mass": (0.5 * (A + np.swapaxes(A, -1, -2))).tolist(),
        "radiation_damping": (0.5 * (B + np.swapaxes(B, -1, -2))).tolist(),
        "max_relative_asymmetry": asym,
        "hydrostatic_stiffness": K.tolist(),
        "displaced_volume": areas["volume"],
        "design_volume": sc["hull"]["design_displacement"] / rho,
        "wetted_area": areas["wetted_area"],
        "frontal_area": areas["frontal_area"],
        "waterplane_area": areas["waterplane_area"],
        "area_variation": variation,
        "area_derivatives": derivs,
        "wall_time": time.perf_counter() - t0,
    }


def summary_json(data):
    """The ``--json`` object: matrices at the stroke frequency, SI units."""
    k = data["stroke_index"]
    return {"boat_file": data["boat_file"],
            "added_mass": data["added_mass"][k], "radiation_damping": data["radiation_damping"][k],
            "hydrostatic_stiffness": data["hydrostatic_stiffness"],
            "displaced_volume": data["displaced_volume"], "wetted_area": data["wetted_area"],
            "frontal_area": data["frontal_area"], "waterplane_area": data["waterplane_area"],
            "area_derivatives": data["area_derivatives"],
            "frequency": data["frequencies"][k], "cadence": data["cadences"][k],
            "solver": data["solver"], "mesh": data["mesh"]}


def convergence(sc, meshes=((40, 16), (80, 32), (80, 64), (160, 64)), cadence=None):
    """Key coefficients at one cadence (default: the scenario's) on several meshes.

    Returns [(panels_length, panels_girth, immersed panels, {name: value})];
    docs/hull-hydrodynamics.md shows the table, made by
    ``python -m rowsim.hull_bem studies/lw1x_race.toml``.
    """
    import capytaine as cpt
    cpt.set_logging("WARNING")
    rho, g = sc["water"]["density"], sc["water"]["gravity"]
    L, a0, p, xm, fb, zc = geometry(sc)
    w = 2.0 * np.pi * (cadence or sc["technique"]["cadence"]) / 60.0
    rows = []
    for nl, ng in meshes:
        full = hull_mesh.hull_mesh(L, a0, p, xm, fb, zc, nl, ng, 0, draft_ratio=draft_ratio(sc))
        A, B = solve_radiation(symmetric_immersed_mesh(full, zc, xm), (0.0, 0.0, -zc), [w], rho, g)
        A, B = A[0], B[0]
        im = hull_mesh.immersed_mesh(full, zc)
        K = hydrostatics(im, (0.0, 0.0, -zc), rho, g)
        vals = {"A11": A[0, 0], "A22": A[1, 1], "A33": A[2, 2], "A44": A[3, 3], "A55": A[4, 4],
                "A66": A[5, 5], "A15": A[0, 4], "A24": A[1, 3],
                "B22": B[1, 1], "B33": B[2, 2], "B44": B[3, 3], "B55": B[4, 4], "B66": B[5, 5],
                "K33": K[2, 2], "K44": K[3, 3], "K55": K[4, 4],
                "V": im.volume, "S": hull_mesh.wetted_areas(im)["wetted_area"]}
        rows.append((nl, ng, int(im.nb_faces), {k: float(v) for k, v in vals.items()}))
    return rows


if __name__ == "__main__":
    import sys
    from .scenario import load
    sc = load(sys.argv[1], check_coefficients=False)
    rows = convergence(sc)
    names = list(rows[0][3])
    ref = rows[-1][3]
    print("| quantity | " + " | ".join(f"{nl} x {ng} ({n})" for nl, ng, n, _ in rows) + " |")
    print("| --- |" + " --- |" * len(rows))
    for k in names:
        cells = [f"{r[3][k]:.5g} ({100 * (r[3][k] / ref[k] - 1):+.2f} %)" for r in rows[:-1]]
        print(f"| {k} | " + " | ".join(cells + [f"{ref[k]:.5g}"]) + " |")
