//! The model's data and constants that the GPU passes and the f64 references share: the parts
//! of the scattering function ([`terms`]), the Fresnel factors ([`fresnel`]) and their bases
//! for the azimuthal table ([`fresnel_basis`]), the quadrature rules ([`quadrature`]), the
//! shade pass's Bessel function ([`bessel`]) and the visibility rule's constants
//! ([`visibility`]). It imports nothing else of the crate: the passes and [`crate::reference`]
//! build on it, never the other way round.

pub mod bessel;
pub mod fresnel;
pub mod fresnel_basis;
pub mod quadrature;
pub mod terms;
pub mod visibility;
