"""6-DoF object poses from RGB-D: anchors cut from detections, reference models, registration and tracking.

The paper's pose stage (Sec. III-D): the target's detection gives anchors (its box grown by 10 %), an estimator
registers what the camera sees to a reference model (a registered mesh file, or one fused from the anchors), and
a Kalman filter refines the pose over time. ``metrics`` scores estimates as BOP and FoundationPose do.
"""
