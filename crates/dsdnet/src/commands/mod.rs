pub mod dmp;
mod dmp_demo;
