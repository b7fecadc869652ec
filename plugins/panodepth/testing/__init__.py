"""Writers of small HorizonNet-format prediction folders (the layout_json specs' `fixture`, the
contract checks and the tests). Nothing here runs in a flow."""
