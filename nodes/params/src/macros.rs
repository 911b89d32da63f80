//! [`declare_params!`](crate::declare_params) and the row checks it expands.

/// Declares a node's parameters as one table; each row states a parameter once.
///
/// ```
/// use serde::{Deserialize, Serialize};
///
/// pioneer_params::declare_params! {
///     /// Every key of `demo: ros__parameters:`.
///     #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
///     #[serde(default, deny_unknown_fields)]
///     pub struct Params {
///         /// Wheel radius R (eq. 3.3).
///         wheel_radius_m: f64 = 0.0975, "m", (x > 0), "distances would be scaled wrong";
///         /// Watchdog on the last command.
///         timeout_s: f64 = 0.5, "s", (x >= 0) "0 = never", "a negative age is never reached";
///         /// Rays per cone.
///         rays: u32 = 5, "rays", (1 <= n <= 64), "0 rays see nothing";
///         /// Frame of the pose.
///         frame_id: String = "odom".into(), "frame", frame_id, "tf2 cannot connect it";
///         /// Publish the transform.
///         enable_tf: bool = true, "bool", -;
///     }
///     applied_at_run_time: |key| key == "timeout_s";
///     cross_checks: Self::radius_small;
/// }
///
/// impl Params {
///     fn radius_small(&self) -> Result<(), pioneer_params::Refusal> {
///         Ok(())
///     }
/// }
///
/// assert_eq!(Params::default().rays, 5);
/// assert_eq!(
///     pioneer_params::describe_from(Params::DESCRIPTIONS, "timeout_s"),
///     Some("s, >= 0 (0 = never). Watchdog on the last command.")
/// );
/// let bad = Params { rays: 0, ..Params::default() };
/// assert_eq!(
///     bad.validate().unwrap_err().to_string(),
///     "parameter `rays` = 0: expected an integer in [1, 64]; 0 rays see nothing"
/// );
/// ```
///
/// A row is `/// what it does` then `name: Type = default, "unit", CHECK ["note"],
/// "consequence";`. The description served to `ros2 param describe` is
/// `unit, range (note). what it does`. CHECK is one of:
/// - `-`: any value of the type (serde refuses a wrong type or an unknown enum choice);
/// - `(x > LO)`, `(x >= LO)`, `(LO <= x <= HI)`, `(LO < x <= HI)`, `(LO <= x < HI)`,
///   `(LO < x < HI)`, `(LO < x < pi)`, `finite`: a finite real in that range;
/// - `(n >= LO)`, `(LO <= n <= HI)`: an integer in that range;
/// - `(each x >= LO)`: every element of an array;
/// - `frame_id` (non-empty, no leading '/'), `non_empty`: a string.
///
/// The note, if any, is appended to the range in both the description and the refusal
/// ("a finite value >= 0 (0 = never)"); the consequence is what goes wrong with a value
/// outside it. `applied_at_run_time:` (default: none) names the keys the node applies while
/// it runs; `cross_checks:` the hand-written checks across fields, run after the rows in the
/// order given.
#[macro_export]
macro_rules! declare_params {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr, $unit:literal, $check:tt
                    $($note:literal)? $(, $consequence:literal)?;
            )*
        }
        $(applied_at_run_time: $applied:expr;)?
        $(cross_checks: $($cross:path),+ $(,)?;)?
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(
                $(#[doc = $doc])*
                #[doc = ""]
                #[doc = concat!(
                    "`", $crate::__param_row!(@desc $unit, $check) $(, " (", $note, ")")?,
                    "`; default `", stringify!($default), "`."
                )]
                pub $field: $ty,
            )*
        }

        impl ::core::default::Default for $name {
            fn default() -> Self {
                $name {
                    $($field: $default,)*
                }
            }
        }

        impl $name {
            /// Key and description of every parameter (`ros2 param describe`).
            pub const DESCRIPTIONS: &'static [(&'static str, &'static str)] = &[
                $((
                    stringify!($field),
                    concat!(
                        $crate::__param_row!(@desc $unit, $check) $(, " (", $note, ")")?,
                        "." $(, $doc)*
                    ),
                ),)*
            ];

            /// Checks every row's range, then the cross-field checks; the first refusal.
            pub fn validate(&self) -> ::core::result::Result<(), $crate::Refusal> {
                $(
                    $crate::__param_row!(
                        @check self, $field, $check, [$($note)?], [$($consequence)?]
                    );
                )*
                $($( $cross(self)?; )+)?
                Ok(())
            }
        }

        impl $crate::NodeParams for $name {
            fn validate(&self) -> ::core::result::Result<(), $crate::Invalid> {
                <$name>::validate(self).map_err(::core::convert::Into::into)
            }

            fn describe(key: &str) -> ::core::option::Option<&'static str> {
                $crate::describe_from(Self::DESCRIPTIONS, key)
            }

            fn applied_at_run_time(key: &str) -> bool {
                let applied: fn(&str) -> bool = $crate::__param_row!(@applied $($applied)?);
                applied(key)
            }
        }
    };
}

/// The pieces one row's CHECK expands to (not for direct use).
#[doc(hidden)]
#[macro_export]
macro_rules! __param_row {
    // Which keys the node applies while it runs (none unless the table says).
    (@applied) => { |_key: &str| false };
    (@applied $applied:expr) => { $applied };

    // The description's "unit, range".
    (@desc $unit:literal, -) => { $unit };
    (@desc $unit:literal, $check:tt) => {
        concat!($unit, ", ", $crate::__param_row!(@range $check))
    };

    (@range (x > $lo:literal)) => { concat!("> ", stringify!($lo)) };
    (@range (x >= $lo:literal)) => { concat!(">= ", stringify!($lo)) };
    (@range (n >= $lo:literal)) => { concat!(">= ", stringify!($lo)) };
    (@range (each x >= $lo:literal)) => { concat!("each >= ", stringify!($lo)) };
    (@range ($lo:literal <= $v:ident <= $hi:literal)) => {
        concat!("in [", stringify!($lo), ", ", stringify!($hi), "]")
    };
    (@range ($lo:literal < x <= $hi:literal)) => {
        concat!("in (", stringify!($lo), ", ", stringify!($hi), "]")
    };
    (@range ($lo:literal <= x < $hi:literal)) => {
        concat!("in [", stringify!($lo), ", ", stringify!($hi), ")")
    };
    (@range ($lo:literal < x < $hi:tt)) => {
        concat!("in (", stringify!($lo), ", ", stringify!($hi), ")")
    };
    (@range finite) => { "finite" };
    (@range frame_id) => { "non-empty, no leading '/'" };
    (@range non_empty) => { "non-empty" };

    // What a refusal says is expected.
    (@expected (x > $lo:literal)) => { concat!("a finite value > ", stringify!($lo)) };
    (@expected (x >= $lo:literal)) => { concat!("a finite value >= ", stringify!($lo)) };
    (@expected (n >= $lo:literal)) => { concat!("an integer >= ", stringify!($lo)) };
    (@expected (each x >= $lo:literal)) => { concat!("finite values >= ", stringify!($lo)) };
    (@expected ($lo:literal <= n <= $hi:literal)) => {
        concat!("an integer ", $crate::__param_row!(@range ($lo <= n <= $hi)))
    };
    (@expected finite) => { "a finite value" };
    (@expected frame_id) => { "a non-empty frame id without a leading '/'" };
    (@expected non_empty) => { "a non-empty name" };
    (@expected $check:tt) => { concat!("a value ", $crate::__param_row!(@range $check)) };

    // Whether the value `$v` (a reference to the field) passes.
    (@ok $v:ident, (x > $lo:literal)) => { $crate::__param_row!(@real $v, |x| x > $crate::Num::to_f64($lo)) };
    (@ok $v:ident, (x >= $lo:literal)) => { $crate::__param_row!(@real $v, |x| x >= $crate::Num::to_f64($lo)) };
    (@ok $v:ident, ($lo:literal <= x <= $hi:literal)) => {
        $crate::__param_row!(@real $v, |x| ($crate::Num::to_f64($lo)..=$crate::Num::to_f64($hi)).contains(&x))
    };
    (@ok $v:ident, ($lo:literal < x <= $hi:literal)) => {
        $crate::__param_row!(@real $v, |x| x > $crate::Num::to_f64($lo) && x <= $crate::Num::to_f64($hi))
    };
    (@ok $v:ident, ($lo:literal <= x < $hi:literal)) => {
        $crate::__param_row!(@real $v, |x| ($crate::Num::to_f64($lo)..$crate::Num::to_f64($hi)).contains(&x))
    };
    (@ok $v:ident, ($lo:literal < x < pi)) => {
        $crate::__param_row!(@real $v, |x| x > $crate::Num::to_f64($lo) && x < ::core::f64::consts::PI)
    };
    (@ok $v:ident, ($lo:literal < x < $hi:literal)) => {
        $crate::__param_row!(@real $v, |x| x > $crate::Num::to_f64($lo) && x < $crate::Num::to_f64($hi))
    };
    (@ok $v:ident, finite) => { $crate::__param_row!(@real $v, |_x| true) };
    (@ok $v:ident, (n >= $lo:literal)) => {
        $crate::Num::to_f64(*$v) >= $crate::Num::to_f64($lo)
    };
    (@ok $v:ident, ($lo:literal <= n <= $hi:literal)) => {{
        let n = $crate::Num::to_f64(*$v);
        ($crate::Num::to_f64($lo)..=$crate::Num::to_f64($hi)).contains(&n)
    }};
    (@ok $v:ident, (each x >= $lo:literal)) => {
        $v.iter()
            .all(|e| $crate::__param_row!(@real e, |x| x >= $crate::Num::to_f64($lo)))
    };
    (@ok $v:ident, frame_id) => { $crate::checks::frame_id($v) };
    (@ok $v:ident, non_empty) => { $crate::checks::non_empty($v) };
    // A finite real for which `$cond` holds (bounds are compared as f64).
    (@real $v:ident, |$x:ident| $cond:expr) => {{
        let $x = $crate::Num::to_f64(*$v);
        $x.is_finite() && $crate::__param_row!(@f64 $x, $cond)
    }};
    (@f64 $x:ident, $cond:expr) => {{
        #[allow(clippy::float_cmp)]
        let ok = $cond;
        ok
    }};

    // How a refused value is printed.
    (@value $v:ident, (each x >= $lo:literal)) => { format!("{:?}", $v) };
    (@value $v:ident, frame_id) => { format!("{:?}", $v) };
    (@value $v:ident, non_empty) => { format!("{:?}", $v) };
    (@value $v:ident, $check:tt) => { $v.to_string() };

    // One row's check in `validate`.
    (@check $self:ident, $field:ident, -, [$($note:literal)?], [$($c:literal)?]) => {};
    (@check $self:ident, $field:ident, $check:tt, [$($note:literal)?], []) => {
        compile_error!(concat!(
            "parameter `", stringify!($field), "` has a range but no consequence"
        ));
    };
    (@check $self:ident, $field:ident, $check:tt, [$($note:literal)?], [$c:literal]) => {
        let v = &$self.$field;
        let ok: bool = $crate::__param_row!(@ok v, $check);
        if !ok {
            return Err($crate::Refusal {
                key: stringify!($field),
                value: $crate::__param_row!(@value v, $check),
                expected: concat!(
                    $crate::__param_row!(@expected $check) $(, " (", $note, ")")?
                ),
                consequence: $c,
            });
        }
    };
}

/// Puts each given flag over its parameter: `put_flags!(flags => params; a, b = conv)` sets
/// `params.a = flags.a.clone()` if `flags.a` is `Some`, and `params.b = conv(&b)` for a flag
/// whose type differs from the parameter's (a `PathBuf` flag of a `String` parameter). The
/// flags struct of a node (q_trainer `train`, recorder `record`) names its fields as the
/// parameters are named; check the result with the parameters' `validate`
/// ([`Refusal::as_flag`](crate::Refusal::as_flag) words a refusal as the flag's).
#[macro_export]
macro_rules! put_flags {
    ($flags:expr => $params:ident; $($field:ident $(= $conv:expr)?),* $(,)?) => {
        $(if let Some(v) = &$flags.$field {
            $params.$field = $crate::put_flags!(@conv v $(, $conv)?);
        })*
    };
    (@conv $v:ident) => { ::core::clone::Clone::clone($v) };
    (@conv $v:ident, $conv:expr) => { $conv($v) };
}
