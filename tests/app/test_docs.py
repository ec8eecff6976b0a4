"""The generated parts of the documentation are current."""
from truckapp.docs import readme_path, update_readme


def test_fmu_readme_variable_table_is_current(model_name):
    assert update_readme(model_name, write=False), f"{readme_path(model_name)}: run python -m truckapp.docs"
