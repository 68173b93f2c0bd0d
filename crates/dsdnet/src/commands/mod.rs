pub mod bench;
pub mod demos;
pub mod dmp;
mod dmp_demo;
pub mod evaluate;
pub mod generate;
pub mod sim;
pub mod train;
