//! The sentence for [`ControlError`], kept apart from `control.rs` while that module is being
//! split into components; it belongs with the error once the split lands.

use crate::control::ControlError;

impl core::fmt::Display for ControlError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ControlError::Model(e) => write!(f, "the robot parameters do not make a model: {e}"),
        }
    }
}

impl core::error::Error for ControlError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ControlError::Model(e) => Some(e),
        }
    }
}
