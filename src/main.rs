fn main() {
    println!("curriculum (being written)");
}
