"""The paper's figures and tables: section 5 (travel and slip) here, with the shared helpers;
sections 3 and 4 (compensation and reconstruction) in compensation/."""
