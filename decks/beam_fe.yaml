title: Cantilever under a 3000 N dead step force, FE only (paper Table 2, FE 5 x 5 row)
# 36 x 5 x 5 mm concrete beam (E 30 GPa, nu 0.22, rho 2300), every component fixed on the face
# x = 0, a dead (fixed-direction) step force of 3000 N along +z on the face x = 36 mm, spread
# uniformly over its 36 nodes (the deck's force rule). F L^2 / EI = 2.49: far beyond small
# deflections; the zone is total Lagrangian, so large rotations are exact and the load stays a
# dead load (nodal forces of fixed direction).
# Material: compressible neo-Hookean (model neo_hookean), linear elasticity with the same Lame
# constants at small strains. St Venant-Kirchhoff (model elastic), used before, has a limit point
# in compression (uniaxial strain: stretch 1/sqrt(3)); at the compressed top edge of the clamp the
# 10 x 10 and 20 x 20 meshes went past it and inverted an element at 150 us, so no converged
# reference existed. Neo-Hookean (psi -> infinity as det F -> 0) runs every mesh through both
# excursions; the 20 x 20 x 144 hex8_reduced run is the reference (benchmarks/beam.md).
# The paper's supports and load application are not in the transcription; this is the reading
# of METHOD.md section 8 (the first extremum time of a geometrically exact beam matches).
#
# Element choice: hex8_full (2 x 2 x 2 Gauss points), 5 x 5 elements in the section as in the
# paper and 72 along x (0.5 mm). Measured on the linear deck beam_linear_fe.yaml (benchmarks/beam.md),
# against the converged solid (30.13 um, 2226 Hz) and Timoshenko (30.28 um, 2219 Hz):
#   hex8_reduced 5 x 5 x 36: 31.27 um, 2184 Hz (+3.8 % / -1.9 %: with 5 elements through the depth a
#       one-point hexahedron carries the bending that varies inside each element only through
#       its hourglass stiffness, and more elements along x do not change that);
#   hex8_full 5 x 5 x 36: 29.50 um (-2.1 %: parasitic shear, which shrinks with the element length);
#   hex8_full 5 x 5 x 72: 29.88 um, 2235 Hz (-0.8 % / +0.4 %): of these, the only 5 x 5 mesh within
#       the issue's targets (2 % static, 1.5 % frequency against Timoshenko). Nothing was tuned: no
#       hourglass coefficient enters hex8_full.
# Time step: safety 0.6. Neo-Hookean stiffens in compression (uniaxial-strain tangent modulus
# mu (1 + 1/l^2) + lambda (1 - ln l) / l^2, 1.9 x lambda + 2 mu at l = 0.7), and the top edge at the
# clamp is strongly compressed, which the reference-configuration estimate does not see: at
# safety 0.9 the 3000 N run goes unstable there at 152 us (10 x 10 x 72 hex8_reduced: 137 us);
# 0.75 and 0.6 give the same maxima to 0.04 % in time and 0.003 % in value. (St Venant-Kirchhoff
# stiffens in tension instead and went unstable at 0.9 at 120 us.)
# Probe: the z displacement of the centre of the end face (point probe, FE interpolation; the
# point (36, 2.5, 2.5) mm is a node of this mesh). The tip vibrates in its first mode with faster
# modes riding on it, which make ripples on the peak plateaus: extrema.csv lists local extrema
# (a ripple maximum and minimum can come a few us apart); benchmarks/beam.py reports the maximum
# of each of the first two excursions. 700 us holds both excursions (the second ends near 640 us).

materials:
  concrete:
    model: neo_hookean
    density: 2300
    young: 30 GPa
    poisson: 0.22

parts:
  beam:
    kind: fe
    material: concrete
    mesh:
      box: {min: [0, 0, 0], max: ["36 mm", "5 mm", "5 mm"], cells: [72, 5, 5]}
    element: hex8_full

constraints:
  - fix: all
    where: {plane: {x: 0}}

loads:
  - force: [0, 0, "3000 N"]
    where: {plane: {x: "36 mm"}}
    history: step

time:
  end: 700 us
  safety: 0.6

output:
  fields: {every: 10 us, variables: [displacement, velocity, stress]}
  probes:
    - {name: tip, point: ["36 mm", "2.5 mm", "2.5 mm"], quantity: displacement, component: z}
  extrema:
    - {probe: tip, count: 2}
