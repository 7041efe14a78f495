//! One module per subcommand; shared flag groups in [`common`].

pub mod calibrate;
pub mod common;
pub mod pose;
pub mod render_chessboards;
