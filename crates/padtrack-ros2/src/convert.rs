//! padtrack's poses as ROS wants them (REP 103: SI units, right-handed,
//! z up).
//!
//! - Position: the bed's (x_mm, y_mm) become (x, y) = (x_mm, y_mm) / 1000
//!   metres in the bed frame, z = 0 (the pad lies on the bed).
//! - Heading: θ (counter-clockwise from bed +x) becomes the rotation by θ
//!   about +z, the unit quaternion (x, y, z, w) = (0, 0, sin θ/2, cos θ/2).
//! - Covariance: padtrack's 3 × 3 over (x_mm, y_mm, θ) becomes the 6 × 6
//!   over (x, y, z, rotation about x, about y, about z) in row-major order:
//!   with the index map x→0, y→1, θ→5 and the scale s = (10⁻³, 10⁻³, 1),
//!   C_ros[m(i)][m(j)] = s_i s_j C[i][j] (mm² → m², mm·rad → m·rad). z,
//!   roll and pitch are not measured: their variances are
//!   [`UNMEASURED_Z_VARIANCE_M2`] and [`UNMEASURED_TILT_VARIANCE_RAD2`],
//!   large enough that a fusing filter (robot_localization, Nav2's AMCL)
//!   gives them no weight, and their covariances with the rest are 0.
//! - Stamps: nanoseconds since the Unix epoch become
//!   builtin_interfaces/Time (sec = ⌊ns / 10⁹⌋, nanosec = ns mod 10⁹).

use padtrack_types::{BedPose, PoseCovariance, RobotPose};

use crate::error::{Error, Result};
use crate::msg::{
    COVARIANCE_6X6_LEN, Header, Point, Pose, PoseArray, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, TfMessage, Time, Transform, TransformStamped, Vector3,
};
use crate::names;

/// Millimetres per metre.
pub const MM_PER_M: f64 = 1000.0;

/// Nanoseconds per second.
const NS_PER_S: u64 = 1_000_000_000;

/// Variance given to z, which padtrack does not measure, m².
pub const UNMEASURED_Z_VARIANCE_M2: f64 = 1.0e6;

/// Variance given to roll and pitch, which padtrack does not measure,
/// rad².
pub const UNMEASURED_TILT_VARIANCE_RAD2: f64 = 1.0e6;

/// Index of padtrack's (x, y, θ) in ROS's (x, y, z, roll, pitch, yaw).
const ROS_INDEX_OF_PADTRACK: [usize; 3] = [0, 1, 5];

/// Metres per unit of padtrack's (x_mm, y_mm, θ): 10⁻³ for the position, 1
/// for the heading.
const SCALE_TO_SI: [f64; 3] = [1.0 / MM_PER_M, 1.0 / MM_PER_M, 1.0];

impl Time {
    /// A stamp from nanoseconds since the Unix epoch; beyond 2038-01-19
    /// (int32 seconds) it is an error.
    pub fn from_unix_nanos(nanos: u64) -> Result<Self> {
        let sec = i32::try_from(nanos / NS_PER_S).map_err(|_| Error::TimeOutOfRange { nanos })?;
        // The remainder is below 10⁹ and fits.
        let nanosec = (nanos % NS_PER_S) as u32;
        Ok(Self { sec, nanosec })
    }

    /// Nanoseconds since the Unix epoch; `None` before it or with
    /// `nanosec` ≥ 10⁹.
    pub fn to_unix_nanos(self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        (u64::from(self.nanosec) < NS_PER_S).then(|| sec * NS_PER_S + u64::from(self.nanosec))
    }
}

/// The rotation by `yaw_rad` about +z.
pub fn yaw_to_quaternion(yaw_rad: f64) -> Quaternion {
    let half = 0.5 * yaw_rad;
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: half.sin(),
        w: half.cos(),
    }
}

/// The rotation about +z of a quaternion, in (−π, π]:
/// atan2(2(wz + xy), 1 − 2(y² + z²)) (roll and pitch are dropped).
pub fn quaternion_to_yaw(q: &Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// A bed pose as a ROS pose in the bed frame, metres.
pub fn bed_pose_to_ros(pose: &BedPose) -> Pose {
    Pose {
        position: Point {
            x: pose.x_mm / MM_PER_M,
            y: pose.y_mm / MM_PER_M,
            z: 0.0,
        },
        orientation: yaw_to_quaternion(pose.theta_rad),
    }
}

/// A ROS pose in the bed frame back as a bed pose (z, roll and pitch
/// dropped).
pub fn ros_pose_to_bed(pose: &Pose) -> BedPose {
    BedPose::new(
        pose.position.x * MM_PER_M,
        pose.position.y * MM_PER_M,
        quaternion_to_yaw(&pose.orientation),
    )
}

/// A bed pose as the transform from the bed frame to the robot's frame.
pub fn bed_pose_to_transform(pose: &BedPose) -> Transform {
    let ros = bed_pose_to_ros(pose);
    Transform {
        translation: Vector3 {
            x: ros.position.x,
            y: ros.position.y,
            z: ros.position.z,
        },
        rotation: ros.orientation,
    }
}

/// padtrack's (x_mm, y_mm, θ) covariance as ROS's row-major 6 × 6 (module
/// docs); `robot` names the robot in the error for an invalid matrix.
pub fn covariance_to_ros(
    covariance: &PoseCovariance,
    robot: &str,
) -> Result<[f64; COVARIANCE_6X6_LEN]> {
    if !covariance.is_valid() {
        return Err(Error::InvalidCovariance {
            robot: robot.to_owned(),
        });
    }
    let mut ros = [0.0; COVARIANCE_6X6_LEN];
    for (i, &row) in ROS_INDEX_OF_PADTRACK.iter().enumerate() {
        for (j, &column) in ROS_INDEX_OF_PADTRACK.iter().enumerate() {
            ros[6 * row + column] = covariance.0[i][j] * SCALE_TO_SI[i] * SCALE_TO_SI[j];
        }
    }
    ros[6 * 2 + 2] = UNMEASURED_Z_VARIANCE_M2;
    ros[6 * 3 + 3] = UNMEASURED_TILT_VARIANCE_RAD2;
    ros[6 * 4 + 4] = UNMEASURED_TILT_VARIANCE_RAD2;
    Ok(ros)
}

/// A header stamped `stamp` in `frame_id`.
fn header(frame_id: &str, stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: frame_id.to_owned(),
    }
}

/// A robot's pose for `/padtrack/<name>/pose`; `stamp` is the frame's
/// capture time on the wall clock (the caller maps the daemon's clock).
pub fn pose_stamped(robot: &RobotPose, frame_id: &str, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: header(frame_id, stamp),
        pose: bed_pose_to_ros(&robot.pose),
    }
}

/// A robot's pose and covariance for `/padtrack/<name>/pose_with_covariance`;
/// `None` when the pose carries no covariance.
pub fn pose_with_covariance_stamped(
    robot: &RobotPose,
    frame_id: &str,
    stamp: Time,
) -> Result<Option<PoseWithCovarianceStamped>> {
    let Some(covariance) = &robot.covariance else {
        return Ok(None);
    };
    let name = names::robot_name(robot)?;
    Ok(Some(PoseWithCovarianceStamped {
        header: header(frame_id, stamp),
        pose: PoseWithCovariance {
            pose: bed_pose_to_ros(&robot.pose),
            covariance: covariance_to_ros(covariance, &name)?,
        },
    }))
}

/// Every robot of a frame for `/padtrack/poses`, in the order given.
pub fn pose_array(robots: &[RobotPose], frame_id: &str, stamp: Time) -> PoseArray {
    PoseArray {
        header: header(frame_id, stamp),
        poses: robots.iter().map(|r| bed_pose_to_ros(&r.pose)).collect(),
    }
}

/// The transforms for `/tf`: from `frame_id` (the bed) to each robot's
/// frame, named as its topics are ([`names::robot_name`]).
pub fn tf_message(robots: &[RobotPose], frame_id: &str, stamp: Time) -> Result<TfMessage> {
    let transforms = robots
        .iter()
        .map(|robot| {
            Ok(TransformStamped {
                header: header(frame_id, stamp),
                child_frame_id: names::robot_name(robot)?,
                transform: bed_pose_to_transform(&robot.pose),
            })
        })
        .collect::<Result<_>>()?;
    Ok(TfMessage { transforms })
}
