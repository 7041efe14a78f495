//! padtrack → ROS: REP 103 units and axes, the covariance, stamps, and
//! topic names.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::{FRAC_PI_2, PI};

use padtrack_ros2::convert::{
    UNMEASURED_TILT_VARIANCE_RAD2, UNMEASURED_Z_VARIANCE_M2, bed_pose_to_ros, covariance_to_ros,
    pose_array, pose_with_covariance_stamped, quaternion_to_yaw, ros_pose_to_bed, tf_message,
    yaw_to_quaternion,
};
use padtrack_ros2::msg::Time;
use padtrack_ros2::names::{
    MAX_TOPIC_NAME_LEN, cmd_vel_topic, pose_topic, pose_with_covariance_topic, robot_name,
    sanitize_name_token, validate_frame_id, validate_full_topic_name, validate_name_token,
};
use padtrack_types::{BedPose, PixelPoint, PoseCovariance, RobotId, RobotPose};

fn robot(id: Option<u32>, name: Option<&str>, pose: BedPose) -> RobotPose {
    RobotPose {
        id: id.map(RobotId),
        name: name.map(str::to_owned),
        pose,
        pixel: PixelPoint::default(),
        quality: 1.0,
        capture_ns: 0,
        covariance: None,
        predicted: false,
    }
}

#[test]
fn positions_become_metres_and_headings_a_rotation_about_z() {
    let ros = bed_pose_to_ros(&BedPose::new(1234.0, -56.0, FRAC_PI_2));
    assert_eq!(
        (ros.position.x, ros.position.y, ros.position.z),
        (1.234, -0.056, 0.0)
    );
    let q = ros.orientation;
    let half = std::f64::consts::FRAC_1_SQRT_2;
    assert_eq!((q.x, q.y), (0.0, 0.0));
    assert!(
        (q.z - half).abs() < 1e-15 && (q.w - half).abs() < 1e-15,
        "{q:?}"
    );
}

#[test]
fn yaw_survives_the_quaternion_over_the_whole_circle() {
    for step in -179..=180 {
        let yaw = f64::from(step) * PI / 180.0;
        let q = yaw_to_quaternion(yaw);
        assert!(
            (q.z * q.z + q.w * q.w - 1.0).abs() < 1e-15,
            "unit quaternion"
        );
        let back = quaternion_to_yaw(&q);
        assert!((back - yaw).abs() < 1e-12, "{yaw} -> {back}");
    }
    let bed = BedPose::new(10.0, 20.0, -2.5);
    let back = ros_pose_to_bed(&bed_pose_to_ros(&bed));
    assert!((back.x_mm - 10.0).abs() < 1e-12 && (back.theta_rad + 2.5).abs() < 1e-12);
}

#[test]
fn covariance_maps_x_y_theta_to_rows_0_1_5_in_si_units() {
    let c = PoseCovariance([[4.0, 1.0, 0.02], [1.0, 9.0, -0.03], [0.02, -0.03, 0.0004]]);
    let ros = covariance_to_ros(&c, "r1").unwrap();
    let at = |row: usize, col: usize| ros[6 * row + col];
    assert!((at(0, 0) - 4e-6).abs() < 1e-18, "mm² -> m²");
    assert!((at(1, 1) - 9e-6).abs() < 1e-18);
    assert!((at(0, 1) - 1e-6).abs() < 1e-18 && at(0, 1) == at(1, 0));
    assert!((at(0, 5) - 2e-5).abs() < 1e-18, "mm·rad -> m·rad");
    assert!((at(5, 1) + 3e-5).abs() < 1e-18);
    assert_eq!(at(5, 5), 0.0004, "rad² unchanged");
    assert_eq!(at(2, 2), UNMEASURED_Z_VARIANCE_M2);
    assert_eq!(at(3, 3), UNMEASURED_TILT_VARIANCE_RAD2);
    assert_eq!(at(4, 4), UNMEASURED_TILT_VARIANCE_RAD2);
    for (row, col) in [(2, 0), (3, 5), (4, 1), (0, 2)] {
        assert_eq!(at(row, col), 0.0, "({row}, {col})");
    }
    let asymmetric = PoseCovariance([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let err = covariance_to_ros(&asymmetric, "r7")
        .unwrap_err()
        .to_string();
    assert!(err.contains("robot r7"), "{err}");
    let nan = PoseCovariance::diagonal(f64::NAN, 0.1);
    assert!(covariance_to_ros(&nan, "r1").is_err());
}

#[test]
fn pose_with_covariance_exists_only_when_the_pose_has_one() {
    let mut r = robot(Some(3), None, BedPose::new(0.0, 0.0, 0.0));
    assert!(
        pose_with_covariance_stamped(&r, "bed", Time::default())
            .unwrap()
            .is_none()
    );
    r.covariance = Some(PoseCovariance::diagonal(2.0, 0.01));
    let msg = pose_with_covariance_stamped(&r, "bed", Time::default())
        .unwrap()
        .unwrap();
    assert!((msg.pose.covariance[0] - 4e-6).abs() < 1e-18);
    assert_eq!(msg.header.frame_id, "bed");
}

#[test]
fn stamps_split_into_seconds_and_nanoseconds() {
    let t = Time::from_unix_nanos(1_766_000_000_987_654_321).unwrap();
    assert_eq!((t.sec, t.nanosec), (1_766_000_000, 987_654_321));
    assert_eq!(t.to_unix_nanos(), Some(1_766_000_000_987_654_321));
    // int32 seconds end in January 2038.
    let err = Time::from_unix_nanos((1u64 << 31) * 1_000_000_000).unwrap_err();
    assert!(err.to_string().contains("int32 seconds"), "{err}");
    assert_eq!(
        Time {
            sec: -1,
            nanosec: 0
        }
        .to_unix_nanos(),
        None
    );
}

#[test]
fn tf_and_pose_array_cover_every_robot_in_order() {
    let robots = [
        robot(Some(1), Some("alpha"), BedPose::new(100.0, 0.0, 0.0)),
        robot(Some(2), None, BedPose::new(0.0, 200.0, PI)),
    ];
    let stamp = Time { sec: 5, nanosec: 6 };
    let array = pose_array(&robots, "bed", stamp);
    assert_eq!(array.poses.len(), 2);
    assert_eq!(array.poses[1].position.y, 0.2);
    let tf = tf_message(&robots, "bed", stamp).unwrap();
    let children: Vec<&str> = tf
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();
    assert_eq!(children, ["alpha", "robot_2"]);
    assert_eq!(tf.transforms[0].header.frame_id, "bed");
    assert_eq!(tf.transforms[0].transform.translation.x, 0.1);
    assert!(pose_array(&[], "bed", stamp).poses.is_empty());
}

#[test]
fn robot_topics_use_the_configured_name_else_robot_id() {
    let named = robot(Some(4), Some("scout"), BedPose::default());
    let unnamed = robot(Some(4), None, BedPose::default());
    assert_eq!(
        pose_topic(&robot_name(&named).unwrap()).unwrap(),
        "/padtrack/scout/pose"
    );
    assert_eq!(
        pose_topic(&robot_name(&unnamed).unwrap()).unwrap(),
        "/padtrack/robot_4/pose"
    );
    assert_eq!(
        pose_with_covariance_topic("scout").unwrap(),
        "/padtrack/scout/pose_with_covariance"
    );
    assert_eq!(cmd_vel_topic("scout").unwrap(), "/scout/cmd_vel");
    let anonymous = robot(None, None, BedPose::default());
    assert!(
        robot_name(&anonymous)
            .unwrap_err()
            .to_string()
            .contains("neither")
    );
}

#[test]
fn names_from_a_calibration_file_are_checked_against_ros_rules() {
    for good in ["r1", "Scout", "robot_12", "_hidden"] {
        assert!(validate_name_token("robot name", good).is_ok(), "{good}");
    }
    for (bad, rule) in [
        ("", "is empty"),
        ("1st", "starts with a digit"),
        ("red-one", "'-'"),
        ("a/b", "'/'"),
        ("double__under", "`__`"),
        ("réd", "'é'"),
        ("two words", "' '"),
    ] {
        let err = validate_name_token("robot name", bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("robot name `{bad}`")), "{err}");
        assert!(err.contains(rule), "{bad}: {err}");
    }
    let named = robot(Some(1), Some("bad name"), BedPose::default());
    assert!(robot_name(&named).is_err());
    let long = "x".repeat(1000);
    let err = validate_name_token("robot name", &format!("{long}-"))
        .unwrap_err()
        .to_string();
    assert!(
        err.len() < 300,
        "a long name is shown truncated: {}",
        err.len()
    );
}

#[test]
fn sanitising_always_gives_a_valid_token() {
    for (raw, clean) in [
        ("red-one", "red_one"),
        ("1st", "robot_1st"),
        ("", "robot_"),
        ("__a__b__", "a_b"),
        ("réd robot", "r_d_robot"),
    ] {
        assert_eq!(sanitize_name_token(raw), clean, "{raw}");
        assert!(validate_name_token("robot name", clean).is_ok(), "{clean}");
    }
}

#[test]
fn full_topic_names_follow_rmw_validate_full_topic_name() {
    assert!(validate_full_topic_name("/padtrack/poses").is_ok());
    for (bad, rule) in [
        ("padtrack/poses", "does not start with `/`"),
        ("/", "names no topic"),
        ("/padtrack/", "ends with `/`"),
        ("/padtrack//poses", "`//`"),
        ("/padtrack/9lives", "starts with a digit"),
        ("/pad-track", "'-'"),
    ] {
        let err = validate_full_topic_name(bad).unwrap_err().to_string();
        assert!(err.contains(rule), "{bad}: {err}");
    }
    let longest = format!("/{}", "a".repeat(MAX_TOPIC_NAME_LEN - 1));
    assert!(validate_full_topic_name(&longest).is_ok());
    let too_long = format!("{longest}a");
    assert!(
        validate_full_topic_name(&too_long)
            .unwrap_err()
            .to_string()
            .contains("more than 247")
    );
    assert!(validate_frame_id("bed").is_ok());
    assert!(validate_frame_id("lab/bed").is_ok());
    assert!(validate_frame_id("/bed").is_err());
    assert!(validate_frame_id("bed frame").is_err());
}
