# Example 2 and Fig. RC1 of Han, Jasour and Williams (ICRA 2022): a deterministic state
# (x1, x2) and an uncertain obstacle; `riskplan contour` draws, for each risk level, the
# true safe set and the sets certified by the VP bound and by Cantelli (jasour2021convex).
#
# The paper prints Example 2's polynomial in jasour2021convex's convention (obstacle where
# g >= 0); it is exactly minus Experiment 1's blob p1. In riskplan's convention (unsafe
# where p <= 0) it is p1, with w ~ beta(9, 0.5) on [0, 1]. p is affine in w, so the true
# risk at a point is exact from the beta distribution function.
#
#   riskplan contour problems/contour_example2.yaml --risk 0.05,0.1,0.2 -o contour.png
name: example2-risk-contours
states: [x1, x2]
parameters:
  w: {dist: beta, a: 9, b: 0.5}
risk: 0.1
obstacles:
  - name: p1
    p: >-
      0.42*x1**5 + 1.18*x1**4*x2 + 0.47*x1**4 - 0.3*x1**3*x2**2 + 0.57*x1**3*x2 - 0.6*x1**3
      + 0.65*x1**2*x2**3 - 0.17*x1**2*x2**2 - 1.87*x1**2*x2 - 0.06*x1**2 - 0.69*x1*x2**4
      + 0.14*x1*x2**3 + 0.85*x1*x2**2 - 0.6*x1*x2 + 0.21*x1 - 0.01*x2**5 + 0.06*x2**4
      + 0.07*x2**3 + 0.41*x2**2 + 0.08*x2 - 0.07 + 0.1*w
