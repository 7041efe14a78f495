//! The chessboard: its size in inner corners (where four squares meet) and
//! the corners' positions on the board plane.

use std::fmt;
use std::str::FromStr;

use opencv::core::{Point3f, Size, Vector};

use crate::error::{Error, Result};

/// Fewest inner corners along either board axis (OpenCV needs > 2).
pub const MIN_BOARD_CORNERS: u32 = 3;
/// Most inner corners along either board axis (printed boards have tens).
pub const MAX_BOARD_CORNERS: u32 = 200;
/// Largest chessboard square, mm.
pub const MAX_SQUARE_MM: f64 = 1000.0;

/// Chessboard size in inner corners (where four squares meet), `COLSxROWS`:
/// a board of 10 × 7 squares is `9x6`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners along a row.
    pub cols: u32,
    /// Inner corners along a column.
    pub rows: u32,
}

impl FromStr for BoardSize {
    type Err = Error;

    /// Parses `COLSxROWS` (`x` or `X`), each from [`MIN_BOARD_CORNERS`] to
    /// [`MAX_BOARD_CORNERS`].
    fn from_str(text: &str) -> Result<Self> {
        let refuse = |reason: String| Error::BoardSize {
            text: text.to_owned(),
            reason,
        };
        let (c, r) = text
            .split_once(['x', 'X'])
            .ok_or_else(|| refuse("expected COLSxROWS inner corners, e.g. 9x6".into()))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| refuse(format!("`{s}` is not a whole number")))
        };
        let size = BoardSize {
            cols: parse(c)?,
            rows: parse(r)?,
        };
        if size.cols < MIN_BOARD_CORNERS || size.rows < MIN_BOARD_CORNERS {
            return Err(refuse(format!(
                "a board needs at least {MIN_BOARD_CORNERS} inner corners along each axis"
            )));
        }
        if size.cols > MAX_BOARD_CORNERS || size.rows > MAX_BOARD_CORNERS {
            return Err(refuse(format!(
                "at most {MAX_BOARD_CORNERS} inner corners along each axis"
            )));
        }
        Ok(size)
    }
}

impl fmt::Display for BoardSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

impl BoardSize {
    /// Number of inner corners.
    pub fn corner_count(&self) -> usize {
        self.cols as usize * self.rows as usize
    }

    pub(crate) fn cv_size(&self) -> Result<Size> {
        let axis = |value: u32| {
            i32::try_from(value).map_err(|_| Error::OutOfRange {
                what: "board corners",
                value: i64::from(value),
            })
        };
        Ok(Size::new(axis(self.cols)?, axis(self.rows)?))
    }

    /// Corner positions on the board plane (z = 0), mm, in OpenCV's order:
    /// row by row, x along a row, (col · square, row · square, 0).
    pub fn object_points(&self, square_mm: f64) -> Vector<Point3f> {
        let mut points = Vector::new();
        for row in 0..self.rows {
            for col in 0..self.cols {
                points.push(Point3f::new(
                    (f64::from(col) * square_mm) as f32,
                    (f64::from(row) * square_mm) as f32,
                    0.0,
                ));
            }
        }
        points
    }
}

/// Checks a square side: finite, > 0 and at most [`MAX_SQUARE_MM`].
pub fn check_square_mm(square_mm: f64) -> Result<f64> {
    if square_mm.is_finite() && square_mm > 0.0 && square_mm <= MAX_SQUARE_MM {
        Ok(square_mm)
    } else {
        Err(Error::SquareSize {
            square_mm,
            max_mm: MAX_SQUARE_MM,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_board_sizes() {
        assert_eq!(
            "9x6".parse::<BoardSize>().ok(),
            Some(BoardSize { cols: 9, rows: 6 })
        );
        assert_eq!(
            "7X5".parse::<BoardSize>().ok(),
            Some(BoardSize { cols: 7, rows: 5 })
        );
        for bad in ["9", "9x", "x6", "2x6", "9x6x3", "-1x6", "a x b", "201x6"] {
            assert!(bad.parse::<BoardSize>().is_err(), "{bad}");
        }
        assert_eq!(BoardSize { cols: 9, rows: 6 }.to_string(), "9x6");
        let error = "2x6".parse::<BoardSize>().unwrap_err().to_string();
        assert!(
            error.contains("`2x6`") && error.contains("at least 3"),
            "{error}"
        );
    }

    #[test]
    fn object_points_are_row_major() {
        let board = BoardSize { cols: 3, rows: 2 };
        let points = board.object_points(10.0);
        assert_eq!(points.len(), 6);
        let p = points.get(4).unwrap();
        assert_eq!((p.x, p.y, p.z), (10.0, 10.0, 0.0));
    }

    #[test]
    fn square_sides_are_bounded() {
        assert_eq!(check_square_mm(25.0).ok(), Some(25.0));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, MAX_SQUARE_MM * 2.0] {
            assert!(check_square_mm(bad).is_err(), "{bad}");
        }
    }
}
