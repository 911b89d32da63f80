//! ROS 2 parameters: values, `--params-file` YAML, precedence, and typed node `Params`.
//!
//! All of it lives in the DDS-free `pioneer_params` (its `table` module: [`ParamTable`],
//! [`ParamValue`], [`read_params_file`]; and the declarations: `declare_params!`,
//! [`NodeParams`], [`Refusal`]), so that a library (the arm's params file, a node core)
//! reads params files as the nodes do without this crate; re-exported here under the old
//! paths.

pub use pioneer_params::table::*;
pub use pioneer_params::{
    FRAME_PREFIX, Invalid, NodeParams, ParamsCheckError, RUNTIME_PARAMS, Refusal, USE_SIM_TIME,
    check_defaults_and_descriptions, check_params_file, check_positive, check_range, describe_from,
    is_runtime_param, node_section_of_params_file,
};
