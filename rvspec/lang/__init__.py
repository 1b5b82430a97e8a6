"""The specification language: grammar -> parse tree (`parser`) -> IR (`build`, `ir`) ->
passes (`passes`: resolve names and kinds, desugar and fold, share subformulas), and the
linter (`lint`) that reads the same IR."""
