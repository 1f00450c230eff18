//! The shape of every enumerated field on the wire: a `u32` newtype with one associated
//! constant per known value.
//!
//! Not a Rust `enum`: another process writes the bytes, and a value outside a Rust enum's
//! variants is undefined behaviour the moment it is read. A newtype holds any `u32`, so an
//! unknown value can be seen, rejected by the receiver's validation and counted.

/// Defines a wire enum: `#[repr(transparent)]` over `u32` (the layout of the field it
/// replaces), one constant per known value, `is_known` for validation,
/// a `Debug` that prints the constant's name, `Pod` (it crosses hosts as its bytes, see
/// `messages`), and `ZeroCopySend` by hand (iceoryx2's derive
/// accepts only `#[repr(C)]`).
macro_rules! wire_enum {
    (
        $(#[$attr:meta])*
        pub struct $name:ident {
            $( $(#[$value_attr:meta])* $value:ident = $raw:literal, )+
        }
    ) => {
        $(#[$attr])*
        ///
        /// A `u32` on the wire; a receiver rejects a value that is none of the constants.
        #[repr(transparent)]
        #[derive(
            Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
            bytemuck::Pod, bytemuck::Zeroable,
            schemars::JsonSchema,
        )]
        #[serde(transparent)]
        pub struct $name(pub u32);

        impl $name {
            $( $(#[$value_attr])* pub const $value: Self = Self($raw); )+

            /// Whether this is one of the known values.
            pub const fn is_known(self) -> bool {
                $(self.0 == $raw)||+
            }
        }

        impl std::fmt::Debug for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                match self.0 {
                    $( $raw => f.write_str(concat!(stringify!($name), "::", stringify!($value))), )+
                    other => write!(f, concat!(stringify!($name), "({})"), other),
                }
            }
        }

        // SAFETY: a `#[repr(transparent)]` `u32`: no pointers, no padding, and every bit
        // pattern is a value of the type, so it can live in shared memory as it is.
        unsafe impl iceoryx2::prelude::ZeroCopySend for $name {}
    };
}

pub(crate) use wire_enum;
