//! CPU f64 twins of the kernels (see the submodules).
