# The `box_arm` cell on a real KUKA arm: joint position commands on IIWA_COMMAND and
# the arm's status on IIWA_STATUS (Drake's LCM iiwa driver), camera images as
# lcmt_image_array on DRAKE_RGBD_CAMERA_IMAGES, Drake's default LCM URL. The estimator
# pairs the contours with the arm's measured pose (the poses the arm reports); see
# docs/real-arm.md. Tested against a simulated arm behind the same channels.
base: box_arm
name: box_arm_lcm
driver: !Lcm {}
estimator_pose: measured
lcm_buses:
  default: {lcm_url: "udpm://239.255.76.67:7667?ttl=0"}  # Drake's default LCM URL
