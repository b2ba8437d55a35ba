//! One module per subcommand; each parses its own arguments and calls into xgs-core.

pub mod eval;
pub mod synth;
