title: "Cantilever under a 3 N dead step force (linear range), mixed SPH-FE, checked against beam theory"
# The beam of beam_fe.yaml (36 x 5 x 5 mm, concrete elasticity as the compressible neo-Hookean
# law of beam_fe.yaml: at 3 N the tip history is St Venant-Kirchhoff's to 3e-10 relative; clamped
# at x = 0, a dead step force along +z spread uniformly over the nodes of the face x = 36 mm) with
# its clamped third in
# SPH four times finer than the FE section: 20 x 20 particles in the section (spacing 0.25 mm)
# over the first 12 mm; FE 5 x 5 in the section (hex8_full, 0.5 mm along x, as beam_fe.yaml) over
# the rest; an overlap of 2 mm (8 particle layers, 4 element layers), rigid Arlequin coupling with
# the paper's weights 0.999 (SPH) / 0.001 (FE).
#
# Clamp and geometry. The particles sit at the centres of cubic cells (cell-centred lattice). The
# lattice is placed so that a particle layer lies ON the clamped face: the SPH region is
# [-0.125, 11.875] mm (particles at x = 0, 0.25, ..., 11.75 mm) and the clamp is a plane
# selection x = 0 with the default tolerance (half the spacing), which picks that layer only; the
# half cell behind the face is held with it. The FE part and the overlap are shifted by the same
# 0.125 mm ([9.875, 36] mm in 52 elements of 0.5024 mm, overlap [9.875, 11.875] mm), so that the
# particle volumes end exactly where the FE overlap elements end. Measured on the linear deck
# (benchmarks/beam.md): this mixed model gives 30.146 um / 2225.2 Hz against the converged solid's
# 30.132 um / 2226.3 Hz; the literal layout (SPH on [0, 12], FE on [10, 36], a box selection of
# the first layer, which lies at x = 0.125 mm) clamps the beam 0.125 mm from its face and is
# 1.0 % too stiff in static bending (29.825 um; beam theory for a beam shorter by 0.125 mm: -1.04 %).
#
# SPH: cubic spline, h = 1.0 x spacing (the zone's default and most accurate stencil). No artificial
# viscosity: a smooth bending vibration has no shock to capture, and the viscosity would only
# damp it. Hourglass coefficient 1.0, the zone's documented default (not tuned): its stored
# energy is at most 0.35 % (3 N) and 0.41 % (3000 N) of the internal energy at this spacing; at
# 1:2 it is 1.15 % (3 N) and 1.34 % (3000 N), and switching it off there makes the beam 1.2 %
# softer in static bending (the penalty, which vanishes for linear fields, stiffens bending by
# about its energy share; benchmarks/beam.md).
# 3 N: linear range, checked against Timoshenko (2219 Hz, 30.28 um) as beam_linear_fe.yaml.
# Safety 0.9: small strains, the reference-configuration estimate holds.

materials:
  concrete:
    model: neo_hookean
    density: 2300
    young: 30 GPa
    poisson: 0.22

parts:
  clamp_sph:
    kind: sph
    material: concrete
    region:
      box: {min: ["-0.125 mm", 0, 0], max: ["11.875 mm", "5 mm", "5 mm"]}
    spacing: 0.25 mm
    smoothing: 1.0
    kernel: cubic_spline
    hourglass: 1.0
    viscosity: {linear: 0.0, quadratic: 0.0}
  beam_fe:
    kind: fe
    material: concrete
    mesh:
      box: {min: ["9.875 mm", 0, 0], max: ["36 mm", "5 mm", "5 mm"], cells: [52, 5, 5]}
    element: hex8_full

couplings:
  - parts: [beam_fe, clamp_sph]
    overlap:
      box: {min: ["9.875 mm", 0, 0], max: ["11.875 mm", "5 mm", "5 mm"]}
    weights: {clamp_sph: 0.999, beam_fe: 0.001}

constraints:
  - fix: all
    where: {plane: {x: 0}}
    parts: [clamp_sph]

loads:
  - force: [0, 0, "3 N"]
    where: {plane: {x: "36 mm"}}
    parts: [beam_fe]
    history: step

time:
  end: 600 us
  safety: 0.9

output:
  fields: {every: 10 us, variables: [displacement, velocity, stress]}
  probes:
    - {name: tip, point: ["36 mm", "2.5 mm", "2.5 mm"], quantity: displacement, component: z}
  extrema:
    - {probe: tip, count: 1}
