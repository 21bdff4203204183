fn main() {
    for a in spall::gpu::list_adapters() {
        println!("{a:?}");
    }
}
