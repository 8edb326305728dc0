// @ts-check
// The page: the service's control room. The drag view records an arcball drag and renders
// it (a live preview, a recorder, uploads, a render panel); the other views list the jobs and
// batches, show one job, inspect its frames, browse the models, start every kind of render,
// and show the account. Each part lives in a module of its own; this one starts them.

import { installAccount } from "./account.js";
import { installBanner } from "./banner.js";
import { updateRecordingControls } from "./controls.js";
import { installForms } from "./forms.js";
import { installInput } from "./input.js";
import { installJobList } from "./joblist.js";
import { installJobs } from "./jobs.js";
import { installJobView } from "./jobview.js";
import { installModels, reloadModels } from "./models.js";
import { installRecording } from "./recording.js";
import { installRouter } from "./router.js";
import { installScenes } from "./scenes.js";
import { installViewer } from "./viewer.js";
import { installView } from "./view.js";

installBanner();
installView();
installInput();
installRecording();
installJobs();
updateRecordingControls();
installScenes(() => document.body.dataset.view === "models" && reloadModels());
installJobList();
installJobView();
installViewer();
installModels();
installForms();
installAccount();
installRouter();
