use proc_macro::TokenStream;
#[proc_macro_attribute]
pub fn constraint(_a: TokenStream, i: TokenStream) -> TokenStream {
    i
}
