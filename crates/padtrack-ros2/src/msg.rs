//! The ROS 2 messages padtrack publishes, their CDR encoding and bounded
//! decoding, and their type descriptions (for the RIHS01 hashes).
//!
//! Field names and order are those of the `.msg` files of ROS 2
//! (builtin_interfaces, std_msgs, geometry_msgs, tf2_msgs, sensor_msgs),
//! which fix the wire layout; padtrack's own [`Health`] is defined by
//! [`HEALTH_MSG_DEFINITION`].

use crate::cdr::{CdrReader, CdrWriter};
use crate::error::Result;
use crate::type_hash::{Field, FieldKind, Primitive, TypeDescription, TypeHash};

/// A ROS 2 message: its type and its CDR form.
pub trait Message: Sized {
    /// The type's description (name and fields), which its hash is taken
    /// over.
    const DESCRIPTION: &'static TypeDescription;

    /// Writes the fields, in order, after whatever `writer` holds.
    fn write_fields(&self, writer: &mut CdrWriter);

    /// Reads the fields, in order.
    fn read_fields(reader: &mut CdrReader<'_>) -> Result<Self>;

    /// The ROS type name, `pkg/msg/Name`.
    fn type_name() -> &'static str {
        Self::DESCRIPTION.type_name
    }

    /// The RIHS01 type hash.
    fn type_hash() -> TypeHash {
        Self::DESCRIPTION.type_hash()
    }

    /// The whole CDR payload: encapsulation header, then the fields.
    fn encode(&self) -> Vec<u8> {
        let mut writer = CdrWriter::new();
        self.write_fields(&mut writer);
        writer.finish()
    }

    /// Decodes a whole CDR payload (header included); trailing bytes
    /// beyond alignment padding are an error.
    fn decode(bytes: &[u8]) -> Result<Self> {
        let mut reader = CdrReader::new(Self::DESCRIPTION.type_name, bytes)?;
        let message = Self::read_fields(&mut reader)?;
        reader.finish()?;
        Ok(message)
    }
}

const F64: FieldKind = FieldKind::Primitive(Primitive::Float64);
const STRING: FieldKind = FieldKind::Primitive(Primitive::String);
const U32: FieldKind = FieldKind::Primitive(Primitive::Uint32);

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch
/// of the clock that stamped it (here the Unix epoch, CLOCK_REALTIME).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds past `sec`, in [0, 10⁹).
    pub nanosec: u32,
}

/// Type description of [`Time`].
pub static TIME: TypeDescription = TypeDescription {
    type_name: "builtin_interfaces/msg/Time",
    fields: &[
        Field::new("sec", FieldKind::Primitive(Primitive::Int32)),
        Field::new("nanosec", U32),
    ],
};

impl Message for Time {
    const DESCRIPTION: &'static TypeDescription = &TIME;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            sec: r.i32()?,
            nanosec: r.u32()?,
        })
    }
}

/// std_msgs/msg/Header: a stamp and the frame the data is in.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// When the data was captured.
    pub stamp: Time,
    /// The coordinate frame (`bed`).
    pub frame_id: String,
}

/// Type description of [`Header`].
pub static HEADER: TypeDescription = TypeDescription {
    type_name: "std_msgs/msg/Header",
    fields: &[
        Field::new("stamp", FieldKind::Nested(&TIME)),
        Field::new("frame_id", STRING),
    ],
};

impl Message for Header {
    const DESCRIPTION: &'static TypeDescription = &HEADER;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.stamp.write_fields(w);
        w.string(&self.frame_id);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            stamp: Time::read_fields(r)?,
            frame_id: r.string()?,
        })
    }
}

/// std_msgs/msg/String (the message of rmw_zenoh's documented examples).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct StringMessage {
    /// The text.
    pub data: String,
}

/// Type description of [`StringMessage`].
pub static STRING_MESSAGE: TypeDescription = TypeDescription {
    type_name: "std_msgs/msg/String",
    fields: &[Field::new("data", STRING)],
};

impl Message for StringMessage {
    const DESCRIPTION: &'static TypeDescription = &STRING_MESSAGE;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.string(&self.data);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self { data: r.string()? })
    }
}

macro_rules! xyz_message {
    ($name:ident, $desc:ident, $type_name:literal, $doc:literal, [$($field:ident),+]) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $(
                #[doc = concat!("The `", stringify!($field), "` component.")]
                pub $field: f64,
            )+
        }

        #[doc = concat!("Type description of [`", stringify!($name), "`].")]
        pub static $desc: TypeDescription = TypeDescription {
            type_name: $type_name,
            fields: &[$(Field::new(stringify!($field), F64)),+],
        };

        impl Message for $name {
            const DESCRIPTION: &'static TypeDescription = &$desc;

            fn write_fields(&self, w: &mut CdrWriter) {
                $(w.f64(self.$field);)+
            }

            fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
                Ok(Self { $($field: r.f64()?),+ })
            }
        }
    };
}

xyz_message!(
    Point,
    POINT,
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Point: a position, metres.",
    [x, y, z]
);
xyz_message!(
    Vector3,
    VECTOR3,
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Vector3: a free vector (metres, m/s or rad/s by context).",
    [x, y, z]
);
xyz_message!(
    Quaternion,
    QUATERNION,
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Quaternion: a rotation, (x, y, z, w) with w the scalar part.",
    [x, y, z, w]
);

/// geometry_msgs/msg/Pose: position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Position, metres.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// Type description of [`Pose`].
pub static POSE: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/Pose",
    fields: &[
        Field::new("position", FieldKind::Nested(&POINT)),
        Field::new("orientation", FieldKind::Nested(&QUATERNION)),
    ],
};

/// Bytes of one [`Pose`] in CDR: seven float64.
const POSE_CDR_BYTES: usize = 7 * 8;

impl Message for Pose {
    const DESCRIPTION: &'static TypeDescription = &POSE;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.position.write_fields(w);
        self.orientation.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            position: Point::read_fields(r)?,
            orientation: Quaternion::read_fields(r)?,
        })
    }
}

/// geometry_msgs/msg/PoseStamped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    /// Capture time and frame.
    pub header: Header,
    /// The pose in `header.frame_id`.
    pub pose: Pose,
}

/// Type description of [`PoseStamped`].
pub static POSE_STAMPED: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/PoseStamped",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("pose", FieldKind::Nested(&POSE)),
    ],
};

impl Message for PoseStamped {
    const DESCRIPTION: &'static TypeDescription = &POSE_STAMPED;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        self.pose.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_fields(r)?,
            pose: Pose::read_fields(r)?,
        })
    }
}

/// geometry_msgs/msg/PoseArray.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseArray {
    /// Capture time and frame.
    pub header: Header,
    /// The poses, all in `header.frame_id`.
    pub poses: Vec<Pose>,
}

/// Type description of [`PoseArray`].
pub static POSE_ARRAY: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/PoseArray",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("poses", FieldKind::NestedSequence(&POSE)),
    ],
};

impl Message for PoseArray {
    const DESCRIPTION: &'static TypeDescription = &POSE_ARRAY;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.sequence_len(self.poses.len());
        for pose in &self.poses {
            pose.write_fields(w);
        }
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        let header = Header::read_fields(r)?;
        let count = r.sequence_len(POSE_CDR_BYTES)?;
        let poses = (0..count)
            .map(|_| Pose::read_fields(r))
            .collect::<Result<_>>()?;
        Ok(Self { header, poses })
    }
}

/// Entries of a 6 × 6 covariance.
pub const COVARIANCE_6X6_LEN: usize = 36;

/// geometry_msgs/msg/PoseWithCovariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6 × 6 covariance over (x, y, z, rotation about x, about
    /// y, about z): m², m·rad, rad².
    pub covariance: [f64; COVARIANCE_6X6_LEN],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; COVARIANCE_6X6_LEN],
        }
    }
}

/// Type description of [`PoseWithCovariance`].
pub static POSE_WITH_COVARIANCE: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/PoseWithCovariance",
    fields: &[
        Field::new("pose", FieldKind::Nested(&POSE)),
        Field::new(
            "covariance",
            FieldKind::PrimitiveArray(Primitive::Float64, COVARIANCE_6X6_LEN as u32),
        ),
    ],
};

impl Message for PoseWithCovariance {
    const DESCRIPTION: &'static TypeDescription = &POSE_WITH_COVARIANCE;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.pose.write_fields(w);
        w.f64_array(&self.covariance);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            pose: Pose::read_fields(r)?,
            covariance: r.f64_array()?,
        })
    }
}

/// geometry_msgs/msg/PoseWithCovarianceStamped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseWithCovarianceStamped {
    /// Capture time and frame.
    pub header: Header,
    /// The pose and its covariance.
    pub pose: PoseWithCovariance,
}

/// Type description of [`PoseWithCovarianceStamped`].
pub static POSE_WITH_COVARIANCE_STAMPED: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/PoseWithCovarianceStamped",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("pose", FieldKind::Nested(&POSE_WITH_COVARIANCE)),
    ],
};

impl Message for PoseWithCovarianceStamped {
    const DESCRIPTION: &'static TypeDescription = &POSE_WITH_COVARIANCE_STAMPED;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        self.pose.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_fields(r)?,
            pose: PoseWithCovariance::read_fields(r)?,
        })
    }
}

/// geometry_msgs/msg/Transform.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    /// Translation, metres.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// Type description of [`Transform`].
pub static TRANSFORM: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/Transform",
    fields: &[
        Field::new("translation", FieldKind::Nested(&VECTOR3)),
        Field::new("rotation", FieldKind::Nested(&QUATERNION)),
    ],
};

impl Message for Transform {
    const DESCRIPTION: &'static TypeDescription = &TRANSFORM;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.translation.write_fields(w);
        self.rotation.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            translation: Vector3::read_fields(r)?,
            rotation: Quaternion::read_fields(r)?,
        })
    }
}

/// geometry_msgs/msg/TransformStamped: the transform from
/// `header.frame_id` to `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Capture time and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Pose of the child frame in the parent frame.
    pub transform: Transform,
}

/// Type description of [`TransformStamped`].
pub static TRANSFORM_STAMPED: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/TransformStamped",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("child_frame_id", STRING),
        Field::new("transform", FieldKind::Nested(&TRANSFORM)),
    ],
};

/// Fewest bytes one [`TransformStamped`] takes in CDR: a stamp (8), two
/// empty strings (5 each) and seven float64 (56).
const TRANSFORM_STAMPED_MIN_CDR_BYTES: usize = 8 + 5 + 5 + 56;

impl Message for TransformStamped {
    const DESCRIPTION: &'static TypeDescription = &TRANSFORM_STAMPED;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.string(&self.child_frame_id);
        self.transform.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_fields(r)?,
            child_frame_id: r.string()?,
            transform: Transform::read_fields(r)?,
        })
    }
}

/// tf2_msgs/msg/TFMessage: what `/tf` carries.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// Type description of [`TfMessage`].
pub static TF_MESSAGE: TypeDescription = TypeDescription {
    type_name: "tf2_msgs/msg/TFMessage",
    fields: &[Field::new(
        "transforms",
        FieldKind::NestedSequence(&TRANSFORM_STAMPED),
    )],
};

impl Message for TfMessage {
    const DESCRIPTION: &'static TypeDescription = &TF_MESSAGE;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.sequence_len(self.transforms.len());
        for transform in &self.transforms {
            transform.write_fields(w);
        }
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        let count = r.sequence_len(TRANSFORM_STAMPED_MIN_CDR_BYTES)?;
        let transforms = (0..count)
            .map(|_| TransformStamped::read_fields(r))
            .collect::<Result<_>>()?;
        Ok(Self { transforms })
    }
}

/// geometry_msgs/msg/Twist: what `cmd_vel` carries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear velocity, m/s (body frame: x forward).
    pub linear: Vector3,
    /// Angular velocity, rad/s (z: counter-clockwise seen from above).
    pub angular: Vector3,
}

/// Type description of [`Twist`].
pub static TWIST: TypeDescription = TypeDescription {
    type_name: "geometry_msgs/msg/Twist",
    fields: &[
        Field::new("linear", FieldKind::Nested(&VECTOR3)),
        Field::new("angular", FieldKind::Nested(&VECTOR3)),
    ],
};

impl Message for Twist {
    const DESCRIPTION: &'static TypeDescription = &TWIST;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.linear.write_fields(w);
        self.angular.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            linear: Vector3::read_fields(r)?,
            angular: Vector3::read_fields(r)?,
        })
    }
}

/// sensor_msgs/msg/RegionOfInterest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RegionOfInterest {
    /// Leftmost column, pixels.
    pub x_offset: u32,
    /// Topmost row, pixels.
    pub y_offset: u32,
    /// Height, pixels (0: the full image).
    pub height: u32,
    /// Width, pixels (0: the full image).
    pub width: u32,
    /// Whether the region is to be rectified.
    pub do_rectify: bool,
}

/// Type description of [`RegionOfInterest`].
pub static REGION_OF_INTEREST: TypeDescription = TypeDescription {
    type_name: "sensor_msgs/msg/RegionOfInterest",
    fields: &[
        Field::new("x_offset", U32),
        Field::new("y_offset", U32),
        Field::new("height", U32),
        Field::new("width", U32),
        Field::new("do_rectify", FieldKind::Primitive(Primitive::Bool)),
    ],
};

impl Message for RegionOfInterest {
    const DESCRIPTION: &'static TypeDescription = &REGION_OF_INTEREST;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.u32(self.x_offset);
        w.u32(self.y_offset);
        w.u32(self.height);
        w.u32(self.width);
        w.bool(self.do_rectify);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            x_offset: r.u32()?,
            y_offset: r.u32()?,
            height: r.u32()?,
            width: r.u32()?,
            do_rectify: r.bool()?,
        })
    }
}

/// sensor_msgs/msg/CameraInfo: the camera's lens model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    /// Capture time and the camera's optical frame.
    pub header: Header,
    /// Image height, pixels.
    pub height: u32,
    /// Image width, pixels.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial` or `equidistant`.
    pub distortion_model: String,
    /// Distortion coefficients, as many as the model has.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major 3 × 3.
    pub k: [f64; 9],
    /// Rectification rotation, row-major 3 × 3.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3 × 4.
    pub p: [f64; 12],
    /// Horizontal binning (0 or 1: none).
    pub binning_x: u32,
    /// Vertical binning (0 or 1: none).
    pub binning_y: u32,
    /// Region of the full-resolution image this info is for.
    pub roi: RegionOfInterest,
}

/// Type description of [`CameraInfo`].
pub static CAMERA_INFO: TypeDescription = TypeDescription {
    type_name: "sensor_msgs/msg/CameraInfo",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("height", U32),
        Field::new("width", U32),
        Field::new("distortion_model", STRING),
        Field::new("d", FieldKind::PrimitiveSequence(Primitive::Float64)),
        Field::new("k", FieldKind::PrimitiveArray(Primitive::Float64, 9)),
        Field::new("r", FieldKind::PrimitiveArray(Primitive::Float64, 9)),
        Field::new("p", FieldKind::PrimitiveArray(Primitive::Float64, 12)),
        Field::new("binning_x", U32),
        Field::new("binning_y", U32),
        Field::new("roi", FieldKind::Nested(&REGION_OF_INTEREST)),
    ],
};

impl Message for CameraInfo {
    const DESCRIPTION: &'static TypeDescription = &CAMERA_INFO;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_sequence(&self.d);
        w.f64_array(&self.k);
        w.f64_array(&self.r);
        w.f64_array(&self.p);
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        self.roi.write_fields(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_fields(r)?,
            height: r.u32()?,
            width: r.u32()?,
            distortion_model: r.string()?,
            d: r.f64_sequence()?,
            k: r.f64_array()?,
            r: r.f64_array()?,
            p: r.f64_array()?,
            binning_x: r.u32()?,
            binning_y: r.u32()?,
            roi: RegionOfInterest::read_fields(r)?,
        })
    }
}

/// sensor_msgs/msg/CompressedImage.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CompressedImage {
    /// Capture time and the camera's optical frame.
    pub header: Header,
    /// `jpeg` or `png` (image_transport's convention).
    pub format: String,
    /// The encoded image.
    pub data: Vec<u8>,
}

/// Type description of [`CompressedImage`].
pub static COMPRESSED_IMAGE: TypeDescription = TypeDescription {
    type_name: "sensor_msgs/msg/CompressedImage",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("format", STRING),
        Field::new("data", FieldKind::PrimitiveSequence(Primitive::Uint8)),
    ],
};

impl Message for CompressedImage {
    const DESCRIPTION: &'static TypeDescription = &COMPRESSED_IMAGE;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.string(&self.format);
        w.u8_sequence(&self.data);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        Ok(Self {
            header: Header::read_fields(r)?,
            format: r.string()?,
            data: r.u8_sequence()?,
        })
    }
}

/// How well the tracker is doing, as diagnostic_msgs/DiagnosticStatus
/// grades it (same numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HealthLevel {
    /// Frames arrive and robots are tracked.
    #[default]
    Ok = 0,
    /// Working, degraded (frames dropped, robots coasting).
    Warn = 1,
    /// Not tracking (no frames).
    Error = 2,
}

/// padtrack_msgs/msg/Health: the tracker's state, once a second.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Health {
    /// Time of the report and the bed frame.
    pub header: Header,
    /// Overall grade.
    pub level: HealthLevel,
    /// Why, in words (empty when all is well).
    pub message: String,
    /// Frames processed per second over the last report period, Hz.
    pub frame_rate_hz: f64,
    /// Robots measured in the last frame.
    pub robots_tracked: u32,
    /// Robots the tracker coasted (predicted, not seen) in the last frame.
    pub robots_predicted: u32,
    /// Frames processed since start.
    pub frames_processed: u64,
    /// Frames the capture queue dropped since start.
    pub frames_dropped: u64,
}

/// The `.msg` definition of [`Health`] (package `padtrack_msgs`), for a
/// ROS 2 workspace that wants to build it; the constants name
/// [`HealthLevel`]'s values and, as constants do, leave the type hash
/// unchanged.
pub const HEALTH_MSG_DEFINITION: &str = "\
uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
std_msgs/Header header
uint8 level
string message
float64 frame_rate_hz
uint32 robots_tracked
uint32 robots_predicted
uint64 frames_processed
uint64 frames_dropped
";

/// Type description of [`Health`].
pub static HEALTH: TypeDescription = TypeDescription {
    type_name: "padtrack_msgs/msg/Health",
    fields: &[
        Field::new("header", FieldKind::Nested(&HEADER)),
        Field::new("level", FieldKind::Primitive(Primitive::Uint8)),
        Field::new("message", STRING),
        Field::new("frame_rate_hz", F64),
        Field::new("robots_tracked", U32),
        Field::new("robots_predicted", U32),
        Field::new("frames_processed", FieldKind::Primitive(Primitive::Uint64)),
        Field::new("frames_dropped", FieldKind::Primitive(Primitive::Uint64)),
    ],
};

impl Message for Health {
    const DESCRIPTION: &'static TypeDescription = &HEALTH;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write_fields(w);
        w.u8(self.level as u8);
        w.string(&self.message);
        w.f64(self.frame_rate_hz);
        w.u32(self.robots_tracked);
        w.u32(self.robots_predicted);
        w.u64(self.frames_processed);
        w.u64(self.frames_dropped);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self> {
        let header = Header::read_fields(r)?;
        let level = match r.u8()? {
            0 => HealthLevel::Ok,
            1 => HealthLevel::Warn,
            2 => HealthLevel::Error,
            other => return Err(r.error(format!("health level {other} is not 0, 1 or 2"))),
        };
        Ok(Self {
            header,
            level,
            message: r.string()?,
            frame_rate_hz: r.f64()?,
            robots_tracked: r.u32()?,
            robots_predicted: r.u32()?,
            frames_processed: r.u64()?,
            frames_dropped: r.u64()?,
        })
    }
}
