//! Pure optics: projections, depth filters, intensity encoding and the
//! eye's pupil function (wave optics, Zernike terms). No GPU here:
//! this is the reference every GPU pass is checked against.

pub mod bessel;
pub mod chromatic;
pub mod depth_filter;
pub mod eye_model;
pub mod frustum;
pub mod intensity;
pub mod psf;
pub mod pupil;
pub mod quadrature;
pub mod transfer;
pub mod typical_eye;
pub mod vsotf;
pub mod wave;
pub mod zernike;

pub use depth_filter::{DepthFilter, FilterError, PlaneStack, PlaneWeights, StoredDepthFilter};
pub use frustum::{FrustumError, Rectangle, ViewFrustum};
pub use intensity::{PlaneEncoder, Quantisation};
pub use transfer::{TransferError, TransferFunction};

/// Dioptric distance (1/m) of a distance in metres.
pub fn diopters(metres: f64) -> f64 {
    1.0 / metres
}

/// Angular size of one arcminute in radians.
pub const ARCMIN: f64 = std::f64::consts::PI / (180.0 * 60.0);
