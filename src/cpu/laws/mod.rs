//! f64 twins of the laws in `shaders/laws/`, function for function: the oracle the kernel tests
//! compare the GPU with. The loops that call them are the kernel twins (`cpu::contact`,
//! `cpu::bond`).

pub mod crushing;
pub mod linear;
pub mod parallel_bond;
