//! A small CDR (OMG XCDR1, as ROS 2 serialises messages) reader for the two
//! ROS 2 image messages padtrack reads, and a writer for tests and tools.
//!
//! A payload starts with a 4-byte encapsulation header (`00 00` big-endian,
//! `00 01` little-endian, then two option bytes). Primitives are aligned to
//! their size, counted from the end of that header; strings are a `u32`
//! length counting a trailing NUL, then the bytes; `uint8[]` is a `u32`
//! count then the bytes.
//!
//! ```text
//! sensor_msgs/msg/Image:           Header header, uint32 height, uint32 width,
//!                                  string encoding, uint8 is_bigendian,
//!                                  uint32 step, uint8[] data
//! sensor_msgs/msg/CompressedImage: Header header, string format, uint8[] data
//! std_msgs/msg/Header:             builtin_interfaces/Time stamp (int32 sec,
//!                                  uint32 nanosec), string frame_id
//! ```

/// Bytes of the encapsulation header.
const ENCAPSULATION_BYTES: usize = 4;

/// Where and why a CDR payload could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdrError {
    /// The field being read (`header.frame_id`, `data`).
    pub field: &'static str,
    /// What is wrong there.
    pub reason: String,
}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

/// A cursor over one CDR payload.
#[derive(Debug)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Reads the encapsulation header.
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        let header = payload.get(..ENCAPSULATION_BYTES).ok_or_else(|| CdrError {
            field: "encapsulation",
            reason: format!("payload of {} bytes has no CDR header", payload.len()),
        })?;
        let little_endian = match (header[0], header[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => {
                return Err(CdrError {
                    field: "encapsulation",
                    reason: format!(
                        "kind {a:02x}{b:02x} is not plain CDR (0000 big-endian or 0001 little-endian)"
                    ),
                });
            }
        };
        Ok(Self {
            body: &payload[ENCAPSULATION_BYTES..],
            pos: 0,
            little_endian,
        })
    }

    fn take(&mut self, field: &'static str, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start
            .checked_add(n)
            .filter(|&e| e <= self.body.len())
            .ok_or_else(|| CdrError {
                field,
                reason: format!(
                    "needs {n} bytes at offset {start}, the payload has {}",
                    self.body.len()
                ),
            })?;
        self.pos = end;
        Ok(&self.body[start..end])
    }

    /// An octet.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1, 1)?[0])
    }

    /// A `uint32`, aligned to 4 bytes.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(field, 4, 4)?.try_into().map_err(|_| CdrError {
            field,
            reason: "short read".into(),
        })?;
        Ok(if self.little_endian {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`, aligned to 4 bytes.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(field)? as i32)
    }

    /// A string; the trailing NUL is dropped.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let len = self.u32(field)? as usize;
        let bytes = self.take(field, 1, len)?;
        let bytes = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        std::str::from_utf8(bytes).map_err(|_| CdrError {
            field,
            reason: "not UTF-8".into(),
        })
    }

    /// A `uint8[]` sequence, lent from the payload.
    pub fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let len = self.u32(field)? as usize;
        self.take(field, 1, len)
    }
}

/// A CDR writer (little- or big-endian) for the same types.
#[derive(Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
    little_endian: bool,
}

impl CdrWriter {
    /// A payload with its encapsulation header (CDR_LE when `little_endian`, else CDR_BE).
    pub fn new(little_endian: bool) -> Self {
        Self {
            buf: vec![0, u8::from(little_endian), 0, 0],
            little_endian,
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - ENCAPSULATION_BYTES).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// An octet.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint32`, aligned to 4 bytes.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        let b = if self.little_endian {
            v.to_le_bytes()
        } else {
            v.to_be_bytes()
        };
        self.buf.extend_from_slice(&b);
        self
    }

    /// An `int32`, aligned to 4 bytes.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.u32(v as u32)
    }

    /// A string: its length with the NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `uint8[]` sequence: its length, the bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
        self
    }

    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// `std_msgs/msg/Header` stamp and frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosHeader<'a> {
    /// Seconds of the stamp.
    pub sec: i32,
    /// Nanoseconds of the stamp, below 10⁹.
    pub nanosec: u32,
    /// The camera's frame id.
    pub frame_id: &'a str,
}

impl RosHeader<'_> {
    /// The stamp in nanoseconds; `None` for the unset (zero) or a
    /// negative stamp.
    pub fn stamp_ns(&self) -> Option<u64> {
        if self.sec < 0 || (self.sec == 0 && self.nanosec == 0) {
            return None;
        }
        Some(self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec))
    }
}

fn read_header<'a>(r: &mut CdrReader<'a>) -> Result<RosHeader<'a>, CdrError> {
    Ok(RosHeader {
        sec: r.i32("header.stamp.sec")?,
        nanosec: r.u32("header.stamp.nanosec")?,
        frame_id: r.string("header.frame_id")?,
    })
}

/// A decoded `sensor_msgs/msg/Image`, lending its pixels.
#[derive(Debug, Clone, Copy)]
pub struct RosImage<'a> {
    /// Stamp and frame id.
    pub header: RosHeader<'a>,
    /// Rows, pixels.
    pub height: u32,
    /// Columns, pixels.
    pub width: u32,
    /// Pixel encoding (`bgr8`, `rgb8`, `mono8`, `bayer_rggb8`, ...).
    pub encoding: &'a str,
    /// Non-zero when multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row (at least width × bytes per pixel).
    pub step: u32,
    /// The pixels, `step` bytes per row.
    pub data: &'a [u8],
}

/// Reads a `sensor_msgs/msg/Image` payload.
pub fn read_image(payload: &[u8]) -> Result<RosImage<'_>, CdrError> {
    let mut r = CdrReader::new(payload)?;
    Ok(RosImage {
        header: read_header(&mut r)?,
        height: r.u32("height")?,
        width: r.u32("width")?,
        encoding: r.string("encoding")?,
        is_bigendian: r.u8("is_bigendian")?,
        step: r.u32("step")?,
        data: r.bytes("data")?,
    })
}

/// A decoded `sensor_msgs/msg/CompressedImage`.
#[derive(Debug, Clone, Copy)]
pub struct RosCompressedImage<'a> {
    /// Stamp and frame id.
    pub header: RosHeader<'a>,
    /// Image format (`jpeg`, `png`).
    pub format: &'a str,
    /// The compressed image.
    pub data: &'a [u8],
}

/// Reads a `sensor_msgs/msg/CompressedImage` payload.
pub fn read_compressed_image(payload: &[u8]) -> Result<RosCompressedImage<'_>, CdrError> {
    let mut r = CdrReader::new(payload)?;
    Ok(RosCompressedImage {
        header: read_header(&mut r)?,
        format: r.string("format")?,
        data: r.bytes("data")?,
    })
}

fn write_header(w: &mut CdrWriter, header: &RosHeader<'_>) {
    w.i32(header.sec)
        .u32(header.nanosec)
        .string(header.frame_id);
}

/// Serialises a `sensor_msgs/msg/Image`.
pub fn write_image(image: &RosImage<'_>, little_endian: bool) -> Vec<u8> {
    let mut w = CdrWriter::new(little_endian);
    write_header(&mut w, &image.header);
    w.u32(image.height)
        .u32(image.width)
        .string(image.encoding)
        .u8(image.is_bigendian)
        .u32(image.step)
        .bytes(image.data);
    w.finish()
}

/// Serialises a `sensor_msgs/msg/CompressedImage`.
pub fn write_compressed_image(image: &RosCompressedImage<'_>, little_endian: bool) -> Vec<u8> {
    let mut w = CdrWriter::new(little_endian);
    write_header(&mut w, &image.header);
    w.string(image.format).bytes(image.data);
    w.finish()
}

/// The `ros2msg` schema text rosbag2 stores for `sensor_msgs/msg/Image`.
pub const ROS2_IMAGE_SCHEMA: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The `ros2msg` schema text rosbag2 stores for `sensor_msgs/msg/CompressedImage`.
pub const ROS2_COMPRESSED_IMAGE_SCHEMA: &str = "std_msgs/Header header\nstring format\nuint8[] data\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_round_trips_in_both_byte_orders() {
        let pixels: Vec<u8> = (0..24).collect();
        let image = RosImage {
            header: RosHeader {
                sec: 12,
                nanosec: 345,
                frame_id: "cam",
            },
            height: 2,
            width: 4,
            encoding: "bgr8",
            is_bigendian: 0,
            step: 12,
            data: &pixels,
        };
        for le in [true, false] {
            let bytes = write_image(&image, le);
            let back = read_image(&bytes).unwrap();
            assert_eq!(back.header, image.header);
            assert_eq!((back.width, back.height, back.step), (4, 2, 12));
            assert_eq!(back.encoding, "bgr8");
            assert_eq!(back.data, &pixels[..]);
            assert_eq!(back.header.stamp_ns(), Some(12_000_000_345));
        }
        // The frame id "cam" (4 bytes with NUL) after two u32s: the u32
        // height is at an aligned offset, and the byte order shows.
        let le = write_image(&image, true);
        assert_eq!(&le[..8], &[0, 1, 0, 0, 12, 0, 0, 0]);
        let be = write_image(&image, false);
        assert_eq!(&be[..8], &[0, 0, 0, 0, 0, 0, 0, 12]);
    }

    #[test]
    fn truncated_payload_names_the_field() {
        let image = RosCompressedImage {
            header: RosHeader {
                sec: 1,
                nanosec: 2,
                frame_id: "camera_optical",
            },
            format: "jpeg",
            data: &[1, 2, 3, 4, 5],
        };
        let bytes = write_compressed_image(&image, true);
        let back = read_compressed_image(&bytes).unwrap();
        assert_eq!(back.format, "jpeg");
        assert_eq!(back.data, &[1, 2, 3, 4, 5]);
        let err = read_compressed_image(&bytes[..bytes.len() - 2]).unwrap_err();
        assert_eq!(err.field, "data");
        let err = read_compressed_image(&[0, 7, 0, 0]).unwrap_err();
        assert_eq!(err.field, "encapsulation");
    }
}
