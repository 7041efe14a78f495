//! One module per subcommand; shared flag groups in [`common`].

/// `println!` that hands a failed write back (`?`) instead of panicking:
/// output into a closed pipe then ends the command quietly (see main).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*)?
    }};
}

pub mod calibrate;
pub mod calibrate_colours;
pub mod common;
pub mod control;
pub mod demo;
pub mod detect;
pub mod gains;
pub mod info;
pub mod keygen;
pub mod noise;
pub mod noise_live;
pub mod pose;
pub mod record;
pub mod recover;
pub mod render_chessboards;
pub mod replay;
pub mod sim;
pub mod track;
