"""The language server of `.mission` files (`rtaa lsp`, the optional extra ``rtaa[lsp]``).

`rtaa.lsp.document` analyses a document without any protocol; `rtaa.lsp.server`
serves it over the Language Server Protocol with pygls. Importing this package
does not import pygls.
"""
