"""Writers of small, valid capture folders in every format the loaders read (the specs'
`fixture`s, the contract checks and the tests). Nothing here runs in a flow."""
