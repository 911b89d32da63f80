//! Reading an input file with a bound on what it may cost; in `pioneer_params` (the params
//! file reader uses it), re-exported here under the old path.

pub use pioneer_params::files::*;
