"""The navigation unit: the IMU, the DVL and the depth sensor on the vehicle's true motion, and
the EKF-SLAM of the vehicle and the panel landmark fed by them and by the vision unit
(paper III-B; DESIGN 4.4; :mod:`models.lib.ekf`). Its ``eta``, ``nu`` and ``panel_pose`` are what
the controller, the reach unit and the autopilot see in place of the truth.
"""
from ..framework.ports import INT32, Input, Output, Param, UnitSpec
from ..lib.arm5e import pose_vector
from ..lib.camera import Camera
from ..lib.params import POSITIVE
from ..lib.sensors import NO_SEABED
from .core import NavigationCore

_POSE = ("m",) * 3 + ("rad",) * 3
_DEG = 3.141592653589793 / 180

PORTS = (
    Input("true_eta", 6, _POSE, "the vehicle's true pose (what the sensors measure)"),
    Input("true_nu", 6, ("m/s",) * 3 + ("rad/s",) * 3, "the vehicle's true body velocity"),
    Input("detected", 1, "1", "the vision unit found the panel", type="Boolean"),
    Input("frame", 1, "1", "the vision unit's frame number", type="Integer"),
    Input("panel_in_camera", 6, _POSE, "T_CP from the vision unit"),
    Input("camera_covariance", 6, ("m2",) * 3 + ("rad2",) * 3, "its covariance's diagonal"),
    Input("camera_mount", 6, _POSE, "T_BC, the camera's pose in the vehicle frame (connect the "
          "vision unit's camera_mount: one mount for both)",
          default=tuple(float(v) for v in pose_vector(Camera().T_BC()))),
    Input("true_panel_pose", 6, _POSE, "the panel's true pose: for the consistency outputs "
          "(nees, relative_error) and the DVL's beams on the panel's wall (the sensor's "
          "physics), never for the estimate"),
    Input("stamp", 1, "s", "the time the vision unit's frame was taken (its stamp; -1: when "
          "it arrives)", default=-1.0),
    Input("hand_detected", 1, "1", "the eye-in-hand camera found the panel (the vision "
          "unit's hand_detected; hand_camera)", type="Boolean"),
    Input("hand_frames", 1, "1", "the eye-in-hand camera's frame count (a new one with "
          "hand_detected: a new detection)", type="Integer"),
    Input("hand_point", 3, "m", "the valve centre the eye-in-hand camera sees best, in its "
          "frame"),
    Input("hand_point_covariance", 3, "m2", "its variances"),
    Input("hand_point_on_panel", 3, "m", "that valve centre in the panel frame"),
    Input("hand_mount", 6, _POSE, "the eye-in-hand camera's pose in the vehicle frame at its "
          "frame (the arm's kinematics)"),
    Output("eta", 6, _POSE, "estimated pose: the EKF's position, the IMU's attitude"),
    Output("nu", 6, ("m/s",) * 3 + ("rad/s",) * 3, "estimated body velocity, the IMU's rates"),
    Output("panel_pose", 6, _POSE, "the panel landmark's pose (0 until it is seen)"),
    Output("landmark", 1, "1", "the panel landmark is in the state", type="Boolean"),
    Output("position_sigma", 3, "m", "the vehicle position's standard deviations"),
    Output("landmark_sigma", 3, "m", "the landmark position's standard deviations"),
    Output("landmark_covariance", 6, "m2", "the landmark position's covariance, world frame: "
           "xx, yy, zz, xy, xz, yz (0 until it is seen)"),
    Output("nis", 3, "1", "the last NIS of the DVL, depth and camera updates (-1: gated out)"),
    Output("nees", 2, "1", "NEES of the vehicle's position and of the landmark's position "
           "against the truth (3 dof each; -1 before the landmark)"),
    Output("relative_error", 3, "m", "the estimated panel position from the vehicle (l - p) "
           "minus the true one, world frame (0 before the landmark)"),
    Output("relative_sigma", 3, "m", "its standard deviations from the covariance"),
    Output("dvl_resets", 1, "1", "times the velocity was re-initialised after a DVL lockout",
           type="Integer"),
    Output("camera_updates", 1, "1", "the camera's detections taken into the filter so far "
           "(the landmark's first among them)", type="Integer"),
    Output("camera_gated", 1, "1", "the camera's detections the innovation gate refused so far",
           type="Integer"),
    Output("dvl_lost", 1, "1", "the DVL's pings without bottom lock so far (the seabed too "
           "near or too far, the beams on the panel's wall, a random dropout)", type="Integer"),
    Output("camera_delay", 1, "s", "the age of the last detection fused, from its image to "
           "the filter (0 without a latency)"),
    Output("sensor_bias", 6, ("m/s2",) * 3 + ("m/s",) * 3, "the filter's estimates of the "
           "accelerometers' bias and the DVL's bias, body frame (0 where not in the state: "
           "accel_bias_prior, dvl_bias_prior)"),
    Output("camera_calibration", 7, ("1",) + ("rad",) * 3 + ("m",) * 3, "the filter's "
           "estimate of the camera's calibration errors: the focal length's relative error, "
           "the rotation and the offset of the true camera from its mount (0 when not in the "
           "state: camera_calibration_prior)"),
    Output("hand_updates", 1, "1", "the eye-in-hand camera's detections taken into the "
           "filter so far", type="Integer"),
    Output("since_camera", 1, "s", "the time since the last detection taken into the filter "
           "(since the start before any)"),
    Param("attitude_sigma", 3, "rad", "IMU attitude noise (roll, pitch, heading)",
          default=(0.01 * _DEG, 0.01 * _DEG, 0.05 * _DEG),
          source="DESIGN 4.4: a realistic 0.05 deg heading noise (Stonefish gives 0.0001 deg)"),
    Param("rate_sigma", 1, "rad/s", "IMU angular-rate noise", default=0.001 * _DEG,
          source="stonefish_ros (DESIGN 4.4)", min=0.0),
    Param("heading_bias", 1, "rad", "a constant IMU heading bias (0: off)", default=0.0,
          source="chosen (DESIGN 4.4: bias on, for the figures)"),
    Param("dvl_sigma", 1, "m/s", "DVL velocity noise", default=0.01,
          source="chosen, realistic (DESIGN 4.4; Stonefish 0.0015)", min=0.0),
    Param("depth_sigma", 1, "m", "depth noise", default=0.02, source="UWSim (DESIGN 4.4)",
          min=0.0),
    Param("dvl_period", 1, "s", "DVL and depth period (5 Hz)", default=0.2,
          source="DESIGN 4.4", min=POSITIVE),
    Param("acceleration_noise", 1, "m2/s3", "the process model's white acceleration noise "
          "(a refused DVL ping is tried again as a manoeuvre: 10 and 100 times it)",
          default=0.005, source="measured (ekf_consistency): the camera NIS in its band; COLA2 "
          "cola2_nav: Q = diag(0.02) (DESIGN 4.4): 87 % of the times", min=0.0),
    Param("delta_velocity", 1, "1", "the prediction driven by the IMU's delta-velocities (its "
          "accelerometers) instead of the constant-velocity model", default=True,
          type="Boolean", source="chosen (the paper's IMU reports attitude and rates "
          "only): the constant-velocity model lags a manoeuvring vehicle; after a push at the "
          "final position the arm and vehicle fed by it limit-cycle (1.25 Hz, 2.7 cm, the "
          "thrusters saturated) and valve_grasp_perturbed succeeds in 9 of 20 start poses, "
          "18 of 20 with it; its DVL NIS is in band (README, Perception)"),
    Param("delta_velocity_sigma", 1, "m/s", "the IMU's delta-velocity noise per sample (20 Hz)",
          default=1.9e-4, source="a MEMS IMU's velocity random walk, 0.05 m/s/sqrt(h) "
          "(Xsens MTi class): 0.05 / 60 * sqrt(0.05 s)", min=0.0),
    Param("initial_sigma", 6, ("m",) * 3 + ("m/s",) * 3, "initial standard deviations of the "
          "position and velocity", default=(2.0 ** 0.5, 2.0 ** 0.5, 0.5 ** 0.5,
                                            0.02 ** 0.5, 0.02 ** 0.5, 0.02 ** 0.5),
          source="COLA2 initial covariance diag(2, 2, 0.5, 0.02, 0.02, 0.02) (DESIGN 4.4)"),
    Param("confirm", 1, "1", "consecutive agreeing sightings before the landmark is added",
          default=4, type="Integer", source="COLA2 cola2_nav: 4 sightings (DESIGN 4.4)",
          min=1, max=1000),
    Param("dvl_lockout", 1, "1", "consecutive refused DVL pings after which the velocity is "
          "re-initialised from the DVL", default=3, type="Integer",
          source="chosen: 0.6 s at 5 Hz", min=1, max=1000),
    Param("camera_noise_scale", 1, "1", "the detector's covariance (for 1 px) times this",
          default=1.0, source="chosen", min=POSITIVE),
    Param("camera_noise_axes", 6, "1", "the detector's variance per axis of the camera "
          "frame (x, y, z, then the rotation vector's) times these, on top of "
          "camera_noise_scale", default=(1.0,) * 6, source="chosen: 1, the detector's own "
          "(robust: measured, docs/model/methods.md)", min=POSITIVE),
    # the realistic world's sensor errors (issue 29; docs/model/realistic.md); the defaults
    # are the ideal world's: none
    Param("dvl_scale_sigma", 1, "1", "the DVL's scale factor error, drawn once per run (a "
          "relative standard deviation)", default=0.0, min=0.0,
          source="chosen: 0, the ideal world (realistic: 0.0035, half of the Teledyne RDI "
          "Explorer's +-0.7 % long-term accuracy taken as 2 sigma)"),
    Param("dvl_bias_sigma", 1, "m/s", "the DVL's velocity bias per axis, drawn once per run",
          default=0.0, min=0.0, source="chosen: 0 (realistic: 0.0035, half of the Explorer's "
          "+-0.7 cm/s offset)"),
    Param("seabed_depth", 1, "m", "the seabed's world z (NED) under the vehicle; 1e4 or "
          "more: no seabed modelled, the DVL always has bottom lock", default=NO_SEABED,
          source="chosen: none (realistic: 3 m below the panel's centre, a test tank's floor)"),
    Param("dvl_min_altitude", 1, "m", "the DVL's minimum altitude for bottom lock",
          default=0.0, min=0.0, source="Teledyne RDI Explorer 600 kHz: 0.7 m (realistic)"),
    Param("dvl_max_altitude", 1, "m", "the beams' maximum slant range", default=NO_SEABED,
          min=0.0, source="Teledyne RDI Explorer 600 kHz: 80 m altitude (realistic)"),
    Param("dvl_beam_angle", 1, "rad", "the Janus beams' angle from the vertical",
          default=30.0 * _DEG, min=0.0, max=1.5,
          source="Teledyne RDI Explorer: 30 deg Janus beams"),
    Param("dvl_position", 3, "m", "the DVL head in the vehicle frame", default=(0.0, 0.0, 0.3),
          source="chosen: under the hull's centre (Girona500's lower hulls, DESIGN 4.1)"),
    Param("panel_wall", 1, "1", "the panel stands on a wall down to the seabed (its plane): "
          "beams meeting it are bad; lock needs three good beams", default=False,
          type="Boolean", source="chosen: off (realistic: on, a panel on a structure's face)"),
    Param("dvl_dropout", 1, "1", "the probability that a ping is lost at random",
          default=0.0, min=0.0, max=1.0, source="chosen: 0 (realistic: 0.02)"),
    Param("dvl_latency", 1, "s", "the DVL's latency: a ping reports the velocity of this long "
          "ago", default=0.0, min=0.0, source="chosen: 0 (realistic: 0.1, the ping's "
          "averaging and the serial link at 5 Hz)"),
    Param("camera_latency", 1, "s", "the image processing's latency: a detection reaches the "
          "filter this long after its image was taken (stamp), fused as if it were taken now",
          default=0.0, min=0.0, source="chosen: 0 (realistic: 0.1, the detector measured on "
          "these machines plus the image's transfer; docs/model/realistic.md)"),
    Param("gyro_bias_sigma", 1, "rad/s", "the AHRS's z gyro bias at turn-on (the heading "
          "drifts on it)", default=0.0, min=0.0, source="chosen: 0 (realistic: 10 deg/h, an "
          "Xsens MTi-300 class MEMS gyro's in-run bias stability)"),
    Param("gyro_bias_walk", 1, "rad/s/sqrt(s)", "the gyro bias's random walk", default=0.0,
          min=0.0, source="chosen: 0 (realistic: 1e-5, the bias stability reached in about "
          "20 s)"),
    Param("accel_bias_sigma", 1, "m/s2", "the accelerometers' bias per axis (into the "
          "delta-velocity; roll and pitch lean by it over g)", default=0.0, min=0.0,
          source="chosen: 0 (realistic: 0.01, 1 mg, a MEMS accelerometer's residual bias)"),
    Param("depth_bias_sigma", 1, "m", "the depth sensor's bias, drawn once per run",
          default=0.0, min=0.0, source="chosen: 0 (realistic: 0.05, +-0.05 % of a 100 m range, "
          "a Keller 33X class sensor's total error band)"),
    # issue 30's fixes to the filter (docs/model/methods.md); the defaults are the paper's
    Param("accel_bias_prior", 1, "m/s2", "the accelerometers' bias as a state of the filter, "
          "its prior standard deviation per axis (0: not in the state, the paper's filter)",
          default=0.0, min=0.0, source="chosen: 0 (the robust method: 0.01, the 1 mg "
          "residual bias of a MEMS accelerometer after calibration, Xsens MTi-300 class)"),
    Param("accel_bias_walk", 1, "m/s2/sqrt(s)", "the accelerometers' bias's random walk in the "
          "filter's model", default=0.0, min=0.0, source="chosen: 0 (the robust method: 1e-5, "
          "the datasheet's 15 ug in-run stability reached in about 200 s)"),
    Param("dvl_bias_prior", 1, "m/s", "the DVL's bias as a state of the filter, its prior "
          "standard deviation per axis (0: not in the state)", default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 0.0035, half the Teledyne RDI Explorer's "
          "+-0.7 cm/s, the datasheet's)"),
    Param("gyro_bias_prior", 1, "rad/s", "the z gyro's bias as a state of the filter, with "
          "the heading's error it integrates (models.lib.ekf): its prior standard deviation "
          "(0, with gyro_walk_prior 0: not in the state)", default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 4.85e-5, an Xsens MTi-300 class AHRS's 10 "
          "deg/h in-run bias stability, as the realistic world draws it)"),
    Param("gyro_walk_prior", 1, "rad/s/sqrt(s)", "the z gyro's bias's random walk in the "
          "filter", default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 1e-5, the realistic world's)"),
    Param("camera_calibration_prior", 3, ("1", "rad", "m"), "the camera's calibration errors "
          "as states of the filter, their prior standard deviations: the focal length's "
          "relative error, the mount's rotation (and the principal point's), its offset (all "
          "0: not in the state)", default=(0.0, 0.0, 0.0), min=0.0,
          source="chosen: 0 (the robust method: 0.005, 0.0095 and 0.005, the calibration's "
          "own uncertainty: Shortis 2015's 0.5 % and 2 px, the hand-eye's 0.5 deg and 5 mm)"),
    Param("delayed_fusion", 1, "1", "a late detection is fused at the time its image was "
          "taken: the camera's pose then (the attitude, the vehicle's dead-reckoned "
          "displacement since), not now; a DVL ping's velocity (stamped dvl_latency old) is "
          "brought to now by the IMU's velocity change since", default=False, type="Boolean",
          source="chosen: off (the paper's filter fuses on arrival)"),
    Param("hand_noise", 1, "m", "the eye-in-hand camera's calibration (its mount on the "
          "wrist, the arm's kinematics) as noise added to each of its points' variances, per "
          "axis", default=0.0, min=0.0, source="chosen: 0 (the robust method: 0.006 m, the "
          "hand-eye calibration's 5 mm and its 0.5 deg at the point's 0.4 m)"),
    Param("manoeuvre_window", 1, "s", "a DVL ping the gate refuses is tried again as a "
          "manoeuvre of at most this long (0: since the last ping, however long)",
          default=0.0, min=0.0, source="chosen: 0 (the robust method: 0.2 s, one ping; "
          "after a bottom lock lost for seconds the unbounded window grew the position's "
          "variance by tens of m2)"),
    Param("seed", 1, "1", "the sensors' noise and the initial estimate", default=0,
          type="Integer", source="scenario seed", min=0, max=INT32[1]),
)

UNIT = UnitSpec(name="navigation", description="IMU, DVL and depth on the true motion; "
                "EKF-SLAM of the vehicle and the panel landmark", ports=PORTS,
                core=NavigationCore, default_step=0.05)
