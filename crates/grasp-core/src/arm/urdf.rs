//! Robot descriptions loaded from URDF.
