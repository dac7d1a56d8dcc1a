// The Antoci et al. (2007) rubber gate, 0.005 m thick x 0.079 m long, hanging from y = 0.079
// (same geometry as the built-in rectangle lower = [0.1, 0], upper = [0.105, 0.079]).
// Structured 4 x 30 quadrilaterals (transfinite + recombine); the edges are physical curves
// named as fsi's edge names, so clamped = ["top"] and loads on "bottom" etc. work.
// Use:  [structure.geometry]  mesh = "meshes/antoci_gate.geo"   (degree sets Q1/Q2)
nx = 4;  ny = 30;
Point(1) = {0.1,   0.0,   0};
Point(2) = {0.105, 0.0,   0};
Point(3) = {0.105, 0.079, 0};
Point(4) = {0.1,   0.079, 0};
Line(1) = {1, 2};   // bottom (free end)
Line(2) = {2, 3};   // right
Line(3) = {3, 4};   // top (clamped in the experiment)
Line(4) = {4, 1};   // left (faces the water)
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
Transfinite Curve{1, 3} = nx + 1;
Transfinite Curve{2, 4} = ny + 1;
Transfinite Surface{1};
Recombine Surface{1};
Physical Surface("gate") = {1};
Physical Curve("bottom") = {1};
Physical Curve("right") = {2};
Physical Curve("top") = {3};
Physical Curve("left") = {4};
